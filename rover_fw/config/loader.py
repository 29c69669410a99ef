"""Load a rover YAML: safe parse, schema validation, errors that name the key path."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pydantic import ValidationError

from hal.yamlio import YamlDocument, YamlError, load_yaml_file, load_yaml_text
from rover_fw.config.schema import RoverConfig

DEFAULT_CONFIG = Path(__file__).with_name("default.yaml")


class ConfigError(ValueError):
    """Invalid configuration; ``problems`` holds one line per bad key."""

    def __init__(self, source: str, problems: list[str]) -> None:
        self.source = source
        self.problems = problems
        super().__init__(f"{source}: invalid configuration:\n  " + "\n  ".join(problems))


def _describe(doc: YamlDocument, err: dict[str, Any]) -> str:
    loc = [p for p in err["loc"] if p not in ("function-after",)]
    path = ".".join(str(p) for p in loc) or "(top level)"
    where = doc.where(loc)
    if err["type"] == "extra_forbidden":
        return f"{where}: {path}: unknown key"
    msg = err["msg"].removeprefix("Value error, ")
    ctx = err.get("ctx") or {}
    expected = ctx.get("expected")
    got = err.get("input")
    tail = f" (expected {expected})" if expected else ""
    if isinstance(got, dict) or msg.startswith(repr(got)):
        return f"{where}: {path}: {msg}{tail}"
    return f"{where}: {path}: got {got!r}: {msg}{tail}"


def validate(doc: YamlDocument) -> RoverConfig:
    """Validate a parsed document against :class:`RoverConfig`."""
    data = doc.data if doc.data is not None else {}
    if not isinstance(data, dict):
        raise ConfigError(doc.source, [f"top level must be a mapping, got {type(data).__name__}"])
    try:
        return RoverConfig.model_validate(data)
    except ValidationError as exc:
        problems = [_describe(doc, e) for e in exc.errors(include_url=False)]
        raise ConfigError(doc.source, problems) from None


def load_config(path: str | Path | None = None) -> RoverConfig:
    """Load ``path`` (defaults for keys it leaves out), or the shipped defaults when None."""
    try:
        doc = load_yaml_file(path if path is not None else DEFAULT_CONFIG)
    except YamlError as exc:
        raise ConfigError(str(path), [str(exc)]) from None
    return validate(doc)


def load_config_text(text: str, source: str = "<string>") -> RoverConfig:
    try:
        doc = load_yaml_text(text, source)
    except YamlError as exc:
        raise ConfigError(source, [str(exc)]) from None
    return validate(doc)
