"""Safe YAML loading that remembers where each key is, for errors that point at a line.

Only ``yaml.safe_load`` semantics: tags such as ``!!python/object`` are refused,
so no config or prompt file can execute code. Aliases are refused where they would
make a reader loop or hang: a node that contains itself, a document that aliases
expand past :data:`MAX_NODES` nodes ("billion laughs"), nesting deeper than the parser
takes; each is a :class:`YamlError` like any other bad file.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

KeyPath = tuple[str | int, ...]

#: Most nodes a document may expand to through its aliases: far above any config, prompt
#: or map file, far below what keeps a reader busy for minutes.
MAX_NODES = 100_000
#: libyaml's safe loader where PyYAML was built with it: the same rules, many times faster.
_SafeLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class YamlError(ValueError):
    """A file that cannot be read as YAML, with the file and line in the message."""


@dataclass
class YamlDocument:
    """Parsed data plus the 1-based line of every key path in it."""

    data: Any
    source: str
    lines: dict[KeyPath, int] = field(default_factory=dict)

    def where(self, path: Sequence[str | int]) -> str:
        """``file:line`` of the deepest known prefix of ``path``."""
        for n in range(len(path), -1, -1):
            line = self.lines.get(tuple(path[:n]))
            if line is not None:
                return f"{self.source}:{line}"
        return self.source


class _Indexer:
    """Walks the node graph as the loaded data will be walked: aliases expanded, bounded."""

    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: dict[KeyPath, int] = {}
        self._budget = MAX_NODES
        self._open: set[int] = set()  # ids of the nodes being walked (an alias cycle hits one)

    def walk(self, node: yaml.Node, path: KeyPath) -> None:
        line = node.start_mark.line + 1
        self._budget -= 1
        if self._budget < 0:
            raise YamlError(
                f"{self.source}:{line}: aliases expand the document past {MAX_NODES} nodes"
            )
        if id(node) in self._open:
            raise YamlError(f"{self.source}:{line}: recursive alias: a node contains itself")
        self.lines.setdefault(path, line)
        self._open.add(id(node))
        if isinstance(node, yaml.MappingNode):
            for key, value in node.value:
                name = key.value if isinstance(key, yaml.ScalarNode) else str(key.value)
                self.lines[(*path, name)] = key.start_mark.line + 1
                self.walk(value, (*path, name))
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                self.walk(item, (*path, i))
        self._open.discard(id(node))


def load_yaml_text(text: str, source: str = "<string>") -> YamlDocument:
    """Parse ``text`` safely; errors name ``source`` and the line."""
    indexer = _Indexer(source)
    loader = _SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is not None:
            indexer.walk(node, ())  # before construction: refuses what would hang a reader
        data = None if node is None else loader.construct_document(node)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        where = f"{source}:{mark.line + 1}:{mark.column + 1}" if mark else source
        raise YamlError(f"{where}: invalid YAML: {exc.problem or exc}") from None
    except yaml.YAMLError as exc:
        raise YamlError(f"{source}: invalid YAML: {exc}") from None
    except RecursionError:  # the composer and our walk recurse once per nesting level
        raise YamlError(f"{source}: invalid YAML: nested too deeply") from None
    finally:
        loader.dispose()
    return YamlDocument(data=data, source=source, lines=indexer.lines)


def load_yaml_file(path: str | Path) -> YamlDocument:
    """Read and parse a YAML file; a missing or unreadable file is a :class:`YamlError`."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise YamlError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise YamlError(f"{p}: cannot read: {exc}") from None
    return load_yaml_text(text, str(p))
