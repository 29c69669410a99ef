"""No file the rover reads can run code or hang its reader: a scan of the product code,
and hostile files.

The scan walks every product module's syntax tree for the loaders that execute what
they read (pickle and its kin, PyYAML's full loaders, ``np.load`` with pickles allowed,
``torch.load`` without ``weights_only=True``, ``eval``/``exec``); the file cases feed
each YAML reader a tag that would run a shell command, aliases that loop or explode,
and a prompt template whose combinations explode.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hal.yamlio import MAX_NODES, YamlError, load_yaml_file, load_yaml_text
from rover_fw.config import ConfigError, load_config
from rover_fw.middleware.prompts import MAX_PROMPTS, PromptError, load_database, load_database_text
from sim_hal.world.occupancy import MapError, load_map

ROOT = Path(__file__).resolve().parents[2]
PRODUCT = ("hal", "drivers", "sim_hal", "statemachine", "rover_fw")
PICKLERS = {"pickle", "cPickle", "_pickle", "dill", "cloudpickle", "shelve", "marshal", "joblib"}
YAML_UNSAFE = {"load", "load_all", "full_load", "full_load_all", "unsafe_load", "unsafe_load_all"}
YAML_LOADERS = {"Loader", "FullLoader", "UnsafeLoader", "UnsafeConstructor", "FullConstructor"}


def _keyword(call: ast.Call, name: str) -> ast.expr | None:
    return next((k.value for k in call.keywords if k.arg == name), None)


def _is_constant(node: ast.expr | None, value: object) -> bool:
    return isinstance(node, ast.Constant) and node.value is value


def unsafe_uses(tree: ast.AST) -> list[str]:
    """What in ``tree`` could execute a file's content, as ``line: what``."""
    found: list[str] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = [node.module or ""] if isinstance(node, ast.ImportFrom) else []
            names += [alias.name for alias in node.names]
            bad = sorted({n.split(".")[0] for n in names} & PICKLERS)
            if bad:
                found.append(f"{node.lineno}: imports {', '.join(bad)}")
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            owner, attr = node.value.id, node.attr
            if owner == "yaml" and attr in YAML_UNSAFE | YAML_LOADERS:
                found.append(f"{node.lineno}: yaml.{attr}")
        elif isinstance(node, ast.Call):
            func = node.func
            if isinstance(func, ast.Name) and func.id in ("eval", "exec"):
                found.append(f"{node.lineno}: {func.id}()")
            elif isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name):
                call = f"{func.value.id}.{func.attr}"
                allow = _keyword(node, "allow_pickle")
                if call in ("np.load", "numpy.load") and not (
                    allow is None or _is_constant(allow, False)
                ):
                    found.append(f"{node.lineno}: {call} with pickles allowed")
                if call == "torch.load" and not _is_constant(_keyword(node, "weights_only"), True):
                    found.append(f"{node.lineno}: torch.load without weights_only=True")
    return found


def test_the_unsafe_use_scan_finds_each_kind() -> None:
    bad = (
        "import pickle\nfrom dill import loads\nimport yaml\nyaml.load(t, Loader=yaml.Loader)\n"
        "np.load(p, allow_pickle=True)\ntorch.load(p)\neval('1')\n"
    )
    found = unsafe_uses(ast.parse(bad))
    assert sorted(int(line.split(":")[0]) for line in found) == [1, 2, 4, 4, 5, 6, 7]
    fine = "yaml.safe_load(t)\nnp.load(p)\nnp.load(p, allow_pickle=False)\n"
    assert unsafe_uses(ast.parse(fine + "torch.load(p, weights_only=True)\n")) == []


def test_no_product_module_loads_a_file_that_can_run_code() -> None:
    problems = []
    for package in PRODUCT:
        for path in sorted((ROOT / package).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            problems += [f"{path.relative_to(ROOT)}:{use}" for use in unsafe_uses(tree)]
    assert problems == []


@pytest.fixture
def hostile(tmp_path: Path) -> tuple[str, Path]:
    """A YAML tag that would create ``marker`` if any loader constructed Python objects."""
    marker = tmp_path / "pwned"
    return f"!!python/object/apply:os.system ['touch {marker}']", marker


def test_no_yaml_reader_runs_a_python_tag(tmp_path: Path, hostile: tuple[str, Path]) -> None:
    tag, marker = hostile
    (tmp_path / "m.png").write_bytes(b"")
    files = {
        "plain.yaml": f"key: {tag}\n",
        "config.yaml": f"limits: {tag}\n",
        "prompts.yaml": f"positive: {tag}\nnegative: {{templates: [a]}}\n",
        "map.yaml": f"image: m.png\nresolution: 0.05\norigin: {tag}\n",
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    readers = [
        (load_yaml_file, "plain.yaml", YamlError),
        (load_config, "config.yaml", ConfigError),
        (load_database, "prompts.yaml", PromptError),
        (load_map, "map.yaml", MapError),
    ]
    for reader, name, error in readers:
        with pytest.raises(error, match="python/object"):
            reader(tmp_path / name)
    assert not marker.exists()


def _alias_bomb(levels: int) -> str:
    """Each level lists the one above nine times: 9**levels leaves from a few lines."""
    lines = ['l0: &l0 ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]']
    lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize(
    ("text", "problem"),
    [
        ("limits: &a [*a]\n", "recursive alias"),
        ("a: &a {b: {c: *a}}\n", "recursive alias"),
        (_alias_bomb(9), f"past {MAX_NODES} nodes"),
        ("a: " + "[" * 5000 + "]" * 5000 + "\n", "invalid YAML"),
    ],
    ids=["self-list", "self-mapping", "billion-laughs", "deep-nesting"],
)
def test_yaml_that_would_loop_or_hang_a_reader_is_an_error(
    tmp_path: Path, text: str, problem: str
) -> None:
    # before: RecursionError escaped every reader, and 9 levels took hours to index
    with pytest.raises(YamlError, match=problem) as err:
        load_yaml_text(text, "bad.yaml")
    assert str(err.value).startswith("bad.yaml")
    (tmp_path / "c.yaml").write_text(text)
    with pytest.raises(ConfigError, match=problem):
        load_config(tmp_path / "c.yaml")


def test_repeated_aliases_within_the_bound_still_load() -> None:
    doc = load_yaml_text("base: &b {x: 1}\none: *b\ntwo: *b\n", "ok.yaml")
    assert doc.data == {"base": {"x": 1}, "one": {"x": 1}, "two": {"x": 1}}


def test_a_template_whose_combinations_explode_is_refused() -> None:
    slot = "(" + "|".join(f"w{i}" for i in range(20)) + ")"
    text = f"positive: {{templates: ['{slot * 4}']}}\nnegative: {{templates: [a]}}\n"
    with pytest.raises(PromptError, match=f"more than {MAX_PROMPTS} prompts"):
        load_database_text(text, "p.yaml")  # 20**4 = 160000 prompts: refused, not built
