"""Prompt databases: the paper's template syntax, shipped databases, errors with line and key."""

from __future__ import annotations

from pathlib import Path

import pytest

from rover_fw.cli import main
from rover_fw.cli.prompts_cmd import render
from rover_fw.middleware.prompts import (
    PromptError,
    load_database,
    load_database_text,
    normalise_target,
    target_database,
)

SIMPLE = """
name: demo
positive:
  templates:
    - "A [desc] photo of a (state) {object}"
  desc: [clear]
  state: ["flat|wide"]
  object: [floor, "ground|hallway"]
negative:
  templates:
    - "a (meaningless) photo"
"""


def test_hierarchical_template_expands_every_combination_in_order() -> None:
    db = load_database_text(SIMPLE)
    assert db.name == "demo"
    assert db.positive == (
        "A clear photo of a flat floor",
        "A clear photo of a flat ground",
        "A clear photo of a flat hallway",
        "A clear photo of a wide floor",
        "A clear photo of a wide ground",
        "A clear photo of a wide hallway",
    )
    assert db.negative == ("a meaningless photo",)
    assert db.prompts == db.positive + db.negative


def test_selective_integration_skips_levels_a_template_does_not_name() -> None:
    text = """
positive:
  templates: ["a (state) {object}", "a {object}", "a [desc] photo"]
  desc: [sharp]
  state: [clean]
  object: [floor]
negative:
  templates: ["a photo with no {context|texture|information}"]
"""
    db = load_database_text(text)
    assert db.positive == ("a clean floor", "a floor", "a sharp photo")
    # the paper's example of in-place expansion as a top-level negative
    assert db.negative == (
        "a photo with no context",
        "a photo with no texture",
        "a photo with no information",
    )


def test_inline_lists_bare_markers_articles_spacing_and_duplicates() -> None:
    text = """
positive:
  templates:
    - "a  photo of a (open | empty) {}"
    - "a photo of a (open) {}"
  object: ["floor"]
negative:
  templates: ["a [ blurry ] image", "a [blurry] image"]
"""
    db = load_database_text(text)
    assert db.positive == ("a photo of an open floor", "a photo of an empty floor")
    assert db.negative == ("a blurry image",)


def test_shipped_navigability_database_holds_the_papers_prompts() -> None:
    db = load_database("builtin:navigability")
    assert db.name == "navigability" and db.source == "builtin:navigability"
    for prompt in ("a photo of a flat floor", "a photo of a clear hallway", "a wide corridor"):
        assert prompt in db.positive
    for prompt in (
        "an incomplete photo of a cluttered space",
        "a photo of a way blocking item",
        "a meaningless photo",
        "a photo with no texture",
    ):
        assert prompt in db.negative
    assert not set(db.positive) & set(db.negative)
    assert len(db.positive) > 50 and len(db.negative) > 30


def test_target_database_is_generated_from_the_target_text() -> None:
    db = target_database("brown teddy bear")
    assert "a photo of a brown teddy bear" in db.positive
    assert "a brown teddy bear" in db.positive
    assert "a photo of an unknown object" in db.negative
    chair = target_database("a red chair")
    assert not any("chair" in p for p in chair.negative)  # never a negative of itself
    assert "a photo of a table" in chair.negative
    assert any("chair" in p for p in db.negative)


def test_target_text_normalisation() -> None:
    assert normalise_target("  teddy   bear ") == "a teddy bear"
    assert normalise_target("apple") == "an apple"
    assert normalise_target("The red door") == "The red door"
    for bad in ("a {cup}", "cup|mug", "<target>", "   "):
        with pytest.raises(PromptError):
            normalise_target(bad)


def test_target_template_without_target_text_is_an_error() -> None:
    with pytest.raises(
        PromptError, match=r"builtin:target:\d+: positive.templates\[0\]: uses <target>"
    ):
        load_database("builtin:target")


def test_unknown_builtin_lists_the_shipped_ones() -> None:
    with pytest.raises(PromptError, match="shipped: navigability, target"):
        load_database("builtin:nope")


BAD = {
    "malformed yaml": ("positive:\n  templates: [a\n", r"db.yaml:\d+:\d+: invalid YAML"),
    "unknown top key": (
        "name: x\npositives: {templates: [a]}\n",
        r"db.yaml:2: positives: unknown key",
    ),
    "unknown set key": (
        "positive:\n  templates: [a]\n  objects: [b]\nnegative:\n  templates: [c]\n",
        r"db.yaml:3: positive.objects: unknown key \(accepted: templates, desc, state, object\)",
    ),
    "empty templates": (
        "positive:\n  templates: []\nnegative:\n  templates: [c]\n",
        r"db.yaml:2: positive.templates: must be a non-empty list",
    ),
    "missing set": ("positive:\n  templates: [a]\n", r"db.yaml:1: missing 'negative' prompt set"),
    "empty level list": (
        "positive:\n  templates: ['a {object}']\n  object: []\nnegative:\n  templates: [c]\n",
        r"db.yaml:3: positive.object: must be a non-empty list",
    ),
    "undefined level": (
        "positive:\n  templates: [ok, 'a [desc] photo']\nnegative:\n  templates: [c]\n",
        r"db.yaml:2: positive.templates\[1\]: \[desc\] needs positive.desc",
    ),
    "stray bar": (
        "positive:\n  templates: [a]\nnegative:\n  templates:\n    - 'x|y photo'\n",
        r"db.yaml:5: negative.templates\[0\]: stray '\|'",
    ),
    "unpaired bracket": (
        "positive:\n  templates: ['a (clean floor']\nnegative:\n  templates: [c]\n",
        r"db.yaml:2: positive.templates\[0\]: stray '\('",
    ),
    "level in the wrong slot": (
        "positive:\n  templates: ['a (desc) photo']\n  desc: [x]\nnegative:\n  templates: [c]\n",
        r"names level 'desc' but \(\) is the state slot",
    ),
    "empty alternative": (
        "positive:\n  templates: ['a (clean|) floor']\nnegative:\n  templates: [c]\n",
        r"db.yaml:2: positive.templates\[0\]: empty alternative",
    ),
    "non-string template": (
        "positive:\n  templates: [3]\nnegative:\n  templates: [c]\n",
        r"db.yaml:2: positive.templates\[0\]: must be a non-empty string, got 3",
    ),
    "brackets in a level term": (
        "positive:\n  templates: ['a {object}']\n  object: ['{x}']\nnegative:\n  templates: [c]\n",
        r"db.yaml:3: positive.object\[0\]: '\{x\}': brackets are only allowed in templates",
    ),
    "set not a mapping": ("positive: [a]\nnegative:\n  templates: [c]\n", r"db.yaml:1: positive"),
    "top level list": ("- a\n", r"db.yaml:1: top level must be a mapping"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_database_is_an_error_naming_line_and_key(case: str) -> None:
    text, pattern = BAD[case]
    with pytest.raises(PromptError, match=pattern):
        load_database_text(text, "db.yaml")


def test_yaml_tags_cannot_execute_code(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    text = f"positive: !!python/object/apply:os.system ['touch {marker}']\n"
    with pytest.raises(PromptError, match="invalid YAML"):
        load_database_text(text)
    assert not marker.exists()


def test_cli_prompts_show_prints_sets(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["prompts", "show", "builtin:target", "--target", "a brown teddy bear"]) == 0
    out = capsys.readouterr().out
    db = target_database("a brown teddy bear")
    assert out == render(db)
    assert f"positive ({len(db.positive)}):\n  a photo of a brown teddy bear\n" in out
    path = tmp_path / "mine.yaml"
    path.write_text(SIMPLE)
    assert main(["prompts", "show", str(path)]) == 0
    assert "negative (1):\n  a meaningless photo\n" in capsys.readouterr().out


def test_cli_prompts_show_reports_errors(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("positive:\n  templates: [a]\n  colour: [red]\nnegative:\n  templates: [b]\n")
    assert main(["prompts", "show", str(path)]) == 2
    assert f"{path}:3: positive.colour: unknown key" in capsys.readouterr().err
    assert main(["prompts", "show", str(tmp_path / "absent.yaml")]) == 2
    assert "no such file" in capsys.readouterr().err
