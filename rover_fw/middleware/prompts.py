"""Prompt databases: the paper's YAML template syntax, expanded once into prompt lists.

A database file (appendix "Text Prompt Generation"; docs/perception.md has the
full grammar)::

    name: navigability
    positive:                       # one *set*; ``negative`` has the same shape
      templates:
        - "a [desc] photo of a (state) {object}"
        - "a photo of a (flat|open) {floor}"     # in-place expansion inside a slot
        - "a (meaningless) photo"                # selective integration: no {object}
      desc: [clear, "sharp|focused"]
      state: ["clean|wide"]
      object: ["floor|ground|hallway"]

Slots: ``[..]`` description, ``(..)`` state, ``{..}`` object. A slot holding its
own level's name (``[desc]``, ``(state)``, ``{object}``) or nothing (``{}``) takes
that level's list from the set; any other content is an inline list ``a|b|c``.
A template without a slot of some level skips that level. Every combination is
generated (cartesian product), whitespace collapsed, ``a`` before a vowel written
``an``, duplicates dropped in order. Problems are :class:`PromptError` naming the
file, line and key.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hal.yamlio import YamlDocument, YamlError, load_yaml_file, load_yaml_text

BUILTIN_DIR = Path(__file__).resolve().parents[1] / "prompts"
LEVELS = {"[": "desc", "(": "state", "{": "object"}
CLOSE = {"[": "]", "(": ")", "{": "}"}
SET_KEYS = ("templates", *LEVELS.values())
TOP_KEYS = ("name", "description", "positive", "negative")
TARGET_PLACEHOLDER = "<target>"
#: Most prompts one set may expand to: the shipped sets have under 100, and every prompt
#: is a text-encoder pass, so a template whose combinations explode is refused up front.
MAX_PROMPTS = 10_000
_SLOT = re.compile(r"\[([^\[\](){}]*)\]|\(([^\[\](){}]*)\)|\{([^\[\](){}]*)\}")
_SPECIAL = set("[](){}|")
_ARTICLE = re.compile(r"\b([Aa]) (?=[AEIOUaeiou])")
_DETERMINERS = {"a", "an", "the", "some", "any", "my", "our", "this", "that", "these", "those"}
_STOPWORDS = _DETERMINERS | {"of", "with", "and", "or", "in", "on", "at", "to"}


class PromptError(ValueError):
    """A prompt database that cannot be compiled; the message names file, line and key."""


@dataclass(frozen=True)
class PromptDatabase:
    """A compiled database: the expanded positive and negative prompt lists."""

    name: str
    positive: tuple[str, ...]
    negative: tuple[str, ...]
    source: str
    description: str = ""

    @property
    def prompts(self) -> tuple[str, ...]:
        """Positive then negative prompts, the order of the text-embedding rows."""
        return self.positive + self.negative


def _key(path: Sequence[str | int]) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


class _Compiler:
    def __init__(self, doc: YamlDocument, substitutions: dict[str, str]) -> None:
        self.doc = doc
        self.subs = substitutions

    def fail(self, path: Sequence[str | int], message: str) -> PromptError:
        where = self.doc.where(path)
        key = _key(path)
        return PromptError(f"{where}: {key}: {message}" if key else f"{where}: {message}")

    def text(self, value: Any, path: tuple[str | int, ...]) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.fail(path, f"must be a non-empty string, got {value!r}")
        for old, new in self.subs.items():
            value = value.replace(old, new)
        if TARGET_PLACEHOLDER in value:
            raise self.fail(path, f"uses {TARGET_PLACEHOLDER} but no target text was given")
        return value

    def alternatives(self, text: str, path: tuple[str | int, ...]) -> list[str]:
        parts = [" ".join(p.split()) for p in text.split("|")]
        if any(not p for p in parts):
            raise self.fail(path, f"empty alternative in {text!r}")
        return parts

    def vocabulary(self, body: dict[str, Any], level: str, path: tuple) -> list[str]:
        values = body[level]
        if not isinstance(values, list) or not values:
            raise self.fail(path, "must be a non-empty list of strings")
        terms: list[str] = []
        for i, value in enumerate(values):
            term = self.text(value, (*path, i))
            if _SPECIAL & set(term.replace("|", "")):
                raise self.fail((*path, i), f"{term!r}: brackets are only allowed in templates")
            terms += self.alternatives(term, (*path, i))
        return terms

    def template(self, text: str, body: dict, set_path: tuple, path: tuple) -> list[str]:
        pieces: list[list[str]] = []
        pos = 0
        for match in _SLOT.finditer(text):
            pieces.append([self.literal(text[pos : match.start()], path)])
            opener = text[match.start()]
            content = next(g for g in match.groups() if g is not None).strip()
            level = LEVELS[opener]
            if content in ("", level):
                if level not in body:
                    raise self.fail(
                        path, f"{opener}{content}{CLOSE[opener]} needs {_key((*set_path, level))}"
                    )
                pieces.append(self.vocabulary(body, level, (*set_path, level)))
            elif content in LEVELS.values():
                raise self.fail(
                    path,
                    f"{opener}{content}{CLOSE[opener]} names level {content!r} "
                    f"but {opener}{CLOSE[opener]} is the {level} slot",
                )
            else:
                pieces.append(self.alternatives(content, path))
            pos = match.end()
        pieces.append([self.literal(text[pos:], path)])
        if math.prod(len(piece) for piece in pieces) > MAX_PROMPTS:
            raise self.fail(path, f"expands to more than {MAX_PROMPTS} prompts")
        return [_tidy("".join(combo)) for combo in itertools.product(*pieces)]

    def literal(self, text: str, path: tuple) -> str:
        bad = _SPECIAL & set(text)
        if bad:
            raise self.fail(
                path,
                f"stray {''.join(sorted(bad))!r}: alternatives a|b go inside [..] (..) or {{..}}, "
                "and brackets must pair",
            )
        return text

    def prompt_set(self, data: dict[str, Any], name: str) -> tuple[str, ...]:
        path = (name,)
        if name not in data:
            raise self.fail((), f"missing {name!r} prompt set")
        body = data[name]
        if not isinstance(body, dict):
            raise self.fail(path, "must be a mapping with 'templates' and level lists")
        for key in body:
            if key not in SET_KEYS:
                raise self.fail((*path, key), f"unknown key (accepted: {', '.join(SET_KEYS)})")
        templates = body.get("templates")
        if not isinstance(templates, list) or not templates:
            raise self.fail((*path, "templates"), "must be a non-empty list of templates")
        prompts: list[str] = []
        for i, value in enumerate(templates):
            text = self.text(value, (*path, "templates", i))
            prompts += self.template(text, body, path, (*path, "templates", i))
            if len(prompts) > MAX_PROMPTS:
                raise self.fail((*path, "templates"), f"expand to more than {MAX_PROMPTS} prompts")
        unique = tuple(dict.fromkeys(prompts))
        return unique

    def compile(self) -> PromptDatabase:
        data = self.doc.data
        if not isinstance(data, dict):
            raise self.fail((), f"top level must be a mapping, got {type(data).__name__}")
        for key in data:
            if key not in TOP_KEYS:
                raise self.fail((key,), f"unknown key (accepted: {', '.join(TOP_KEYS)})")
        name = data.get("name", Path(self.doc.source).stem)
        if not isinstance(name, str) or not name:
            raise self.fail(("name",), f"must be a non-empty string, got {name!r}")
        description = data.get("description", "")
        if not isinstance(description, str):
            raise self.fail(("description",), "must be a string")
        positive = self.prompt_set(data, "positive")
        negative = self.prompt_set(data, "negative")
        return PromptDatabase(name, positive, negative, self.doc.source, description.strip())


def _tidy(text: str) -> str:
    return _ARTICLE.sub(r"\1n ", " ".join(text.split()))


def resolve(ref: str) -> Path:
    """``builtin:NAME`` -> the shipped ``rover_fw/prompts/NAME.yaml``; anything else a path."""
    if ref.startswith("builtin:"):
        name = ref.removeprefix("builtin:")
        path = BUILTIN_DIR / f"{name}.yaml"
        if not path.is_file():
            shipped = ", ".join(sorted(p.stem for p in BUILTIN_DIR.glob("*.yaml")))
            raise PromptError(f"{ref}: no such builtin prompt database (shipped: {shipped})")
        return path
    return Path(ref).expanduser()


def compile_document(doc: YamlDocument, target: str | None = None) -> PromptDatabase:
    """Compile a parsed database; ``target`` fills ``<target>`` (see :func:`target_database`)."""
    subs = {TARGET_PLACEHOLDER: normalise_target(target)} if target is not None else {}
    db = _Compiler(doc, subs).compile()
    if target is not None:
        words = _content_words(target)
        kept = tuple(p for p in db.negative if not words & _content_words(p))
        if not kept:
            raise PromptError(
                f"{doc.source}: negative: every prompt mentions the target {target!r}"
            )
        db = PromptDatabase(db.name, db.positive, kept, db.source, db.description)
    return db


def load_database(ref: str | Path, target: str | None = None) -> PromptDatabase:
    """Load and compile a database file (or ``builtin:NAME``)."""
    path = resolve(str(ref)) if isinstance(ref, str) else ref
    try:
        if isinstance(ref, str) and ref.startswith("builtin:"):
            doc = load_yaml_text(path.read_text(encoding="utf-8"), ref)  # errors say builtin:NAME
        else:
            doc = load_yaml_file(path)
    except YamlError as exc:
        raise PromptError(str(exc)) from None
    return compile_document(doc, target)


def load_database_text(text: str, source: str = "<string>", target: str | None = None):
    """Compile a database given as YAML text (tests, tools)."""
    try:
        doc = load_yaml_text(text, source)
    except YamlError as exc:
        raise PromptError(str(exc)) from None
    return compile_document(doc, target)


def normalise_target(text: str) -> str:
    """The target phrase as it goes into templates: one spacing, with an article.

    ``teddy bear`` becomes ``a teddy bear``; a phrase that already starts with a
    determiner is kept. Template syntax characters are refused so a target text
    cannot change the database's structure.
    """
    phrase = " ".join(str(text).split())
    if not phrase:
        raise PromptError("target text is empty")
    bad = (_SPECIAL | set("<>")) & set(phrase)
    if bad:
        raise PromptError(f"target text {text!r} must not contain {''.join(sorted(bad))!r}")
    first = phrase.split()[0].lower()
    if first not in _DETERMINERS:
        phrase = ("an " if first[0] in "aeiou" else "a ") + phrase
    return phrase


def _content_words(text: str) -> set[str]:
    return {w for w in re.findall(r"[a-z0-9]+", text.lower()) if w not in _STOPWORDS}


def target_database(text: str, template: str | Path = "builtin:target") -> PromptDatabase:
    """The target database generated from ``text`` ("a brown teddy bear").

    The template's ``<target>`` becomes the normalised phrase; negative prompts
    sharing a content word with the target (``chair`` for "a red chair") are dropped
    so the target can never count against itself.
    """
    return load_database(template, target=text)
