"""The rover YAML: defaults documented, bad files rejected with the key named."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from pydantic import BaseModel

from rover_fw.config import ConfigError, RoverConfig, load_config, load_config_text
from rover_fw.config.loader import DEFAULT_CONFIG


def _leaf_paths(model: type[BaseModel], prefix: str = "") -> set[str]:
    paths: set[str] = set()
    for name, field in model.model_fields.items():
        ann = field.annotation
        if isinstance(ann, type) and issubclass(ann, BaseModel):
            paths |= _leaf_paths(ann, f"{prefix}{name}.")
        else:
            paths.add(f"{prefix}{name}")
    return paths


def _yaml_leaves(data: dict, prefix: str = "") -> set[str]:
    out: set[str] = set()
    for key, value in data.items():
        if isinstance(value, dict):
            out |= _yaml_leaves(value, f"{prefix}{key}.")
        else:
            out.add(f"{prefix}{key}")
    return out


def test_default_yaml_documents_every_key_and_equals_the_schema_defaults() -> None:
    data = yaml.safe_load(DEFAULT_CONFIG.read_text())
    assert _yaml_leaves(data) == _leaf_paths(RoverConfig)
    assert load_config(DEFAULT_CONFIG) == RoverConfig()
    lines = [ln for ln in DEFAULT_CONFIG.read_text().splitlines() if ln.startswith("    ")]
    assert all("#" in ln or ln.strip().startswith("-") for ln in lines)


def test_partial_file_takes_defaults_for_the_rest() -> None:
    config = load_config_text("limits:\n  throttle_cap: 0.1\n")
    assert config.limits.throttle_cap == 0.1
    assert config.geometry.gear_ratio == 16.0
    assert config.pipeline.grid_rows == 2 and config.pipeline.grid_cols == 3


def test_empty_file_is_all_defaults() -> None:
    assert load_config_text("") == RoverConfig()


BAD = {
    "wrong type": ("geometry:\n  wheel_radius_m: big\n", "geometry.wheel_radius_m", "'big'"),
    "unknown key": ("pipeline:\n  grid_colums: 3\n", "pipeline.grid_colums", "unknown key"),
    "out of range": ("limits:\n  throttle_cap: 1.5\n", "limits.throttle_cap", "1.5"),
    "malformed device": (
        "devices:\n  esc: 'dronecan:pcan:usb1'\n",
        "devices.esc",
        "CAN interface 'pcan' is not one of socketcan, virtual, udp_multicast",
    ),
    "unknown scheme": ("devices:\n  fc: 'msp:/dev/ttyS0'\n", "devices.fc", "accepted: mavlink"),
    "bad literal": ("geometry:\n  drive: tank\n", "geometry.drive", "'omni_x' or 'differential'"),
    "duplicate esc ids": ("esc:\n  wheel_ids: [1, 1, 2, 3]\n", "esc", "four distinct"),
    "top level list": ("- a\n- b\n", "top level", "mapping"),
    "no lidar": ("devices:\n  lidar: null\n", "devices.lidar", "require_lidar"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_names_the_key_and_the_value(case: str) -> None:
    text, key, detail = BAD[case]
    with pytest.raises(ConfigError) as err:
        load_config_text(text, "rover.yaml")
    message = str(err.value)
    assert key in message
    assert detail in message


def test_error_points_at_the_line_of_the_key() -> None:
    text = "limits:\n  distance_limit_m: 100\n  throttle_cap: -3\n"
    with pytest.raises(ConfigError) as err:
        load_config_text(text, "rover.yaml")
    assert "rover.yaml:3: limits.throttle_cap" in str(err.value)


def test_every_problem_is_reported_at_once() -> None:
    text = "limits:\n  throttle_cap: 2\ngeometry:\n  gear_ratio: 0\n  wheels: 4\n"
    with pytest.raises(ConfigError) as err:
        load_config_text(text)
    assert len(err.value.problems) == 3


def test_invalid_yaml_gives_line_and_column() -> None:
    with pytest.raises(ConfigError, match=r"rover.yaml:\d+:\d+: invalid YAML"):
        load_config_text("limits:\n  throttle_cap: [0.2\n", "rover.yaml")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_config(tmp_path / "absent.yaml")


def test_yaml_cannot_execute_code(tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    text = f"limits: !!python/object/apply:os.system ['touch {marker}']\n"
    with pytest.raises(ConfigError, match="invalid YAML"):
        load_config_text(text)
    assert not marker.exists()


def _cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "rover_fw", *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_config_check_prints_the_resolved_config(tmp_path: Path) -> None:
    path = tmp_path / "rover.yaml"
    path.write_text("devices:\n  esc: 'vesc:virtual:bus0'\n")
    out = _cli("config", "check", str(path))
    assert out.returncode == 0, out.stderr
    resolved = yaml.safe_load(out.stdout)
    assert resolved["devices"]["esc"] == "vesc:virtual:bus0"
    assert resolved["limits"]["throttle_cap"] == 0.2


def test_config_check_rejects_six_kinds_of_bad_config(tmp_path: Path) -> None:
    cases = {
        "type.yaml": ("camera:\n  fps: fast\n", "camera.fps"),
        "unknown.yaml": ("supervisor:\n  halt_distance: 1\n", "supervisor.halt_distance"),
        "range.yaml": ("limits:\n  throttle_cap: 0\n", "limits.throttle_cap"),
        "device.yaml": ("devices:\n  lidar: 'lds2d:LD06'\n", "devices.lidar"),
        "syntax.yaml": ("a: [\n", "invalid YAML"),
    }
    for name, (text, needle) in cases.items():
        (tmp_path / name).write_text(text)
        out = _cli("config", "check", str(tmp_path / name))
        assert out.returncode == 2, name
        assert needle in out.stderr, (name, out.stderr)
    out = _cli("config", "check", str(tmp_path / "missing.yaml"))
    assert out.returncode == 2 and "no such file" in out.stderr


def test_config_devices_lists_every_scheme() -> None:
    out = _cli("config", "devices")
    assert out.returncode == 0
    for needle in ("dronecan:", "vesc:", "mavlink:", "genicam:", "opencv:", "lds2d:"):
        assert needle in out.stdout


def test_cli_version_and_help() -> None:
    out = _cli("--version")
    assert out.returncode == 0 and out.stdout.startswith("rover-fw ")
    out = _cli("--help")
    assert out.returncode == 0 and "config" in out.stdout


DOCS_CONFIGS = sorted(
    p
    for p in (Path(__file__).resolve().parents[2] / "docs/eval").glob("*.yaml")
    if "SRC" not in yaml.safe_load(p.read_text())  # pairs manifests, not rover configs
)


@pytest.mark.parametrize("path", DOCS_CONFIGS, ids=lambda p: p.name)
def test_the_configs_the_docs_run_are_valid(path: Path) -> None:
    """docs/eval.md's commands pass these to --config: a renamed key must fail here."""
    config = load_config(path)
    assert config.limits.time_limit_s == 300.0
