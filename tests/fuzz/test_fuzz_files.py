"""Prompt YAML, rover config YAML, and map YAML with its image, as an operator might botch them.

Inputs: documents built from each format's own keys with values of every YAML type
(including anchors and aliases), the shipped files damaged byte by byte, and, for maps,
images of any size, depth and channel count, encoded and then damaged. Each reader
either returns a usable result or raises its own error naming the file; nothing
else escapes, and nothing takes long.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st
from support.fuzzing import FUZZ, mutated

from rover_fw.config import ConfigError, RoverConfig, load_config_text
from rover_fw.config.loader import DEFAULT_CONFIG
from rover_fw.middleware.prompts import (
    BUILTIN_DIR,
    MAX_PROMPTS,
    PromptDatabase,
    PromptError,
    load_database_text,
)
from sim_hal.world.occupancy import FREE, OCCUPIED, UNKNOWN, MapError, load_map

pytestmark = pytest.mark.fuzz

scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(2**70), 2**70),
    st.floats(),
    st.text(max_size=20),
    st.binary(max_size=8),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4)
    ),
    max_leaves=12,
)
SOURCE = "fuzz.yaml"


def damaged_file(path: Path) -> st.SearchStrategy[str]:
    return mutated(st.just(path.read_bytes())).map(lambda b: b.decode("latin-1"))


def yaml_text(documents: st.SearchStrategy[object]) -> st.SearchStrategy[str]:
    """Documents dumped as YAML, sometimes with their repeats written as anchors/aliases."""
    return documents.map(lambda d: yaml.dump(d, Dumper=yaml.SafeDumper, allow_unicode=True))


template_text = st.text(alphabet="ab <>[](){}|", max_size=30)
prompt_sets = st.fixed_dictionaries(
    {"templates": st.lists(template_text, max_size=4)},
    optional={
        level: st.lists(st.text(alphabet="ab |[", max_size=10), max_size=4)
        for level in ("desc", "state", "object")
    },
)
prompt_docs = st.fixed_dictionaries(
    {},
    optional={
        "name": values,
        "description": values,
        "positive": prompt_sets | values,
        "negative": prompt_sets | values,
        "extra": values,
    },
)
shipped_prompts = sorted(BUILTIN_DIR.glob("*.yaml"))


@FUZZ
@given(
    st.one_of(
        yaml_text(prompt_docs),
        st.sampled_from(shipped_prompts).flatmap(damaged_file),
        st.text(max_size=200),
    ),
    st.none() | st.text(max_size=20),
)
def test_prompt_databases_compile_or_name_the_problem(text: str, target: str | None) -> None:
    try:
        db = load_database_text(text, SOURCE, target=target)
    except PromptError as exc:
        assert SOURCE in str(exc) or "target text" in str(exc)
        return
    assert isinstance(db, PromptDatabase)
    for prompts in (db.positive, db.negative):
        assert 0 < len(prompts) <= MAX_PROMPTS
        assert all(p and not set(p) & set("[](){}|") for p in prompts)


def _paths(data: dict, prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for key, value in data.items():
        out.append((*prefix, key))
        if isinstance(value, dict):
            out += _paths(value, (*prefix, key))
    return out


CONFIG_PATHS = _paths(yaml.safe_load(DEFAULT_CONFIG.read_text()))


@st.composite
def config_docs(draw: st.DrawFn) -> dict:
    """A config that sets a few real keys (and maybe a wrong one) to any value."""
    doc: dict = {}
    for path in draw(st.lists(st.sampled_from(CONFIG_PATHS), min_size=1, max_size=4)):
        node = doc
        for key in path[:-1]:
            child = node.setdefault(key, {})
            node = child if isinstance(child, dict) else node
        node[path[-1]] = draw(values | st.sampled_from(["udpin:127.0.0.1:0", "lds2d:LD06:/x"]))
    return doc


@FUZZ
@given(st.one_of(yaml_text(config_docs()), damaged_file(DEFAULT_CONFIG)))
def test_rover_configs_validate_or_name_each_bad_key(text: str) -> None:
    try:
        config = load_config_text(text, SOURCE)
    except ConfigError as exc:
        assert exc.problems and all(line.startswith(SOURCE) for line in exc.problems)
        return
    assert isinstance(config, RoverConfig)


images = st.builds(
    lambda h, w, channels, depth, seed: np.random.default_rng(seed).integers(
        0, np.iinfo(depth).max, (h, w, channels) if channels > 1 else (h, w), dtype=depth
    ),
    st.integers(1, 24),
    st.integers(1, 24),
    st.sampled_from([1, 2, 3, 4]),
    st.sampled_from([np.uint8, np.uint16]),
    st.integers(0, 2**32 - 1),
)
IMAGE_NAMES = ("m.png", "m.pgm", "m.bmp")  # written by the test; any other name is missing
numbers = st.one_of(st.floats(), st.integers(-5, 5), scalars)
map_docs = st.fixed_dictionaries(
    {"image": st.sampled_from([*IMAGE_NAMES, "none.png", ""]) | scalars},
    optional={
        "resolution": st.floats(1e-3, 1.0) | numbers,
        "origin": st.lists(st.floats(-50, 50) | numbers, max_size=4) | values,
        "occupied_thresh": st.floats(0, 1) | numbers,
        "free_thresh": st.floats(0, 1) | numbers,
        "negate": st.sampled_from([0, 1]) | scalars,
        "mode": st.sampled_from(["trinary", "scale", "raw"]) | scalars,
    },
)


@st.composite
def image_files(draw: st.DrawFn, suffix: str) -> bytes:
    """An image encoded as ``suffix`` where OpenCV can write it, maybe damaged; else junk."""
    image = draw(images)
    try:
        ok, encoded = cv2.imencode(suffix, image)
    except cv2.error:  # e.g. two channels, or colour for .pgm: no such file can be written
        ok, encoded = False, None
    raw = encoded.tobytes() if ok else draw(st.binary(max_size=64))
    return draw(st.just(raw) | mutated(st.just(raw)))


@FUZZ
@given(map_docs, st.data())
def test_maps_load_usable_or_name_the_key(
    tmp_path_factory: pytest.TempPathFactory, doc: dict, data: st.DataObject
) -> None:
    folder = tmp_path_factory.mktemp("map")
    image = doc["image"]
    if image in IMAGE_NAMES:
        (folder / image).write_bytes(data.draw(image_files(Path(image).suffix)))
    text = yaml.safe_dump(doc).encode()
    (folder / "map.yaml").write_bytes(data.draw(st.just(text) | mutated(st.just(text))))
    try:
        grid_map = load_map(folder / "map.yaml")
    except MapError as exc:
        assert str(folder / "map.yaml") in str(exc)
        return
    assert all(math.isfinite(v) for v in grid_map.origin)
    assert math.isfinite(grid_map.resolution) and grid_map.resolution > 0
    assert grid_map.grid.dtype == np.int8 and grid_map.grid.ndim == 2 and grid_map.grid.size > 0
    assert set(np.unique(grid_map.grid)) <= {FREE, OCCUPIED, UNKNOWN}
