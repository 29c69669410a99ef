"""Which files of an ONNX export a rover needs, and which cached prompt embeddings fit it.

Shared by the bundle (what to ship) and the doctor (what must be there), so both
agree on what "the models" and "the prompt cache" of a configuration are.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from rover_fw.config.schema import Pipeline
from rover_fw.perception.encoders.ort_backend import METADATA, tower_file

TOKENIZER = "tokenizer.json"


def measured(pipeline: Pipeline) -> bool:
    """``auto`` in encoder or precision: the rover times every variant the export has."""
    return "auto" in (pipeline.encoder, pipeline.precision)


def required_files(pipeline: Pipeline) -> tuple[str, ...]:
    """What the encoder cannot start without: metadata, tokenizer, the fp32 text tower (text
    is encoded once and cached) and, at a fixed precision, that image tower."""
    base = (METADATA, TOKENIZER, tower_file("text", "fp32"))
    return base if measured(pipeline) else (*base, tower_file("visual", pipeline.precision))


def visual_towers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.glob("visual*.onnx"))


def missing_files(pipeline: Pipeline, folder: Path) -> list[str]:
    """Required files that are absent or empty (a copy cut short), and with ``auto`` a
    note when the export has no image tower at all."""
    missing = [
        f
        for f in required_files(pipeline)
        if not (folder / f).is_file() or not (folder / f).stat().st_size
    ]
    if measured(pipeline) and not visual_towers(folder):
        missing.append("visual*.onnx")
    return missing


def shipped_files(pipeline: Pipeline, folder: Path) -> tuple[str, ...]:
    """What a bundle carries of the export: the required files, or with ``auto`` all of
    them (every variant is a candidate; pin pipeline.precision to ship one tower)."""
    if measured(pipeline):
        return tuple(sorted(p.name for p in folder.iterdir() if p.is_file()))
    return required_files(pipeline)


def text_cache_id(meta: dict[str, Any]) -> str:
    """The text cache key of an export's encoder, from its metadata alone.

    The same string as ``Encoder.cache_id`` (``ModelInfo.model_id`` + text precision)
    of an :class:`OrtEncoder` on that export, without loading its towers.
    """
    return f"{meta['model']}@{meta['weights_id']}/fp32"


def cached_prompts(directory: Path) -> dict[Path, tuple[str, frozenset[str]]]:
    """Each readable cache file of ``directory``: its key and the prompts it holds."""
    found: dict[Path, tuple[str, frozenset[str]]] = {}
    for path in sorted(directory.glob("*.npz")) if directory.is_dir() else ():
        try:
            with np.load(path, allow_pickle=False) as data:
                found[path] = (str(data["cache_id"]), frozenset(map(str, data["texts"])))
        except (OSError, ValueError, KeyError):
            continue  # the encoder rebuilds an unreadable file; it is no cache here either
    return found
