"""Build an open_clip model from a name plus a pretrained tag or a local checkpoint (torch).

Shared by the torch backend and ``rover-fw model export``, so the weights a user
exports are loaded exactly as the torch rover loads them. Imports torch: only the
torch backend and the exporter may import this module.
"""

from __future__ import annotations

import difflib
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import open_clip
import torch

from rover_fw.perception.encoders.base import ModelInfo, WeightsError, file_sha256
from rover_fw.perception.slicer import InputSpec, ResizeMode

log = logging.getLogger(__name__)


@dataclass
class LoadedModel:
    """An eval-mode open_clip model, its tokenizer and what the pipeline needs to know."""

    model: Any  # open_clip.CLIP / CustomTextCLIP
    tokenizer: Any  # open_clip tokenizer (callable texts -> LongTensor)
    info: ModelInfo


def register_model_config(name: str, config_file: str | Path | None) -> None:
    """Make a custom architecture JSON known to open_clip under ``name`` (its file stem)."""
    if config_file is None:
        return
    path = Path(config_file).expanduser()
    if not path.is_file():
        raise WeightsError(f"{path}: no such open_clip model config (for model {name!r})")
    try:
        cfg = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise WeightsError(f"{path}: not a JSON model config: {exc}") from None
    missing = [k for k in ("embed_dim", "vision_cfg", "text_cfg") if k not in cfg]
    if missing:
        raise WeightsError(f"{path}: model config lacks {', '.join(missing)}")
    if path.stem != name:
        raise WeightsError(
            f"{path}: defines model {path.stem!r} (open_clip names it by file stem) "
            f"but the configured model is {name!r}"
        )
    open_clip.add_model_config(path)


def check_model_name(name: str) -> None:
    known = open_clip.list_models()
    if name not in known:
        close = difflib.get_close_matches(name, known, n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise WeightsError(f"unknown open_clip model {name!r}{hint}")


def _create(name: str, pretrained: str | None, weights: str | None) -> tuple[Any, str]:
    if weights is not None:
        path = Path(weights).expanduser()
        if not path.is_file():
            raise WeightsError(
                f"{path}: no such weights file (expected an open_clip checkpoint for {name})"
            )
        try:  # a file path as ``pretrained`` is open_clip's own local-checkpoint route
            model = open_clip.create_model(name, pretrained=str(path), weights_only=True)
        except Exception as exc:  # torch/safetensors raise many types for a bad file
            detail = " ".join(str(exc).split())[:300]
            raise WeightsError(
                f"{path}: not a usable checkpoint for model {name}: {type(exc).__name__}: {detail}"
            ) from None
        return model, file_sha256(path)
    if pretrained is None:
        raise WeightsError(f"model {name}: give a pretrained tag or a weights file (--weights)")
    try:
        model = open_clip.create_model(name, pretrained=pretrained, require_pretrained=True)
    except Exception as exc:
        detail = " ".join(str(exc).split())[:300]
        raise WeightsError(
            f"pretrained weights {name}/{pretrained} could not be loaded from the hub cache "
            f"({type(exc).__name__}: {detail}); on an offline rover pass --weights PATH"
        ) from None
    return model, f"pretrained:{pretrained}"


def load_open_clip(
    name: str,
    pretrained: str | None = None,
    weights: str | None = None,
    model_config_file: str | None = None,
    resize_mode: ResizeMode | None = None,
) -> LoadedModel:
    """Load ``name`` with ``weights`` (a local file, wins) or ``pretrained`` (hub cache)."""
    register_model_config(name, model_config_file)
    check_model_name(name)
    model, weights_id = _create(name, pretrained, weights)
    model.eval()
    cfg = open_clip.get_model_preprocess_cfg(model)
    size = cfg.get("size", 224)
    size = (size, size) if isinstance(size, int) else tuple(size)
    spec = InputSpec(
        size=(int(size[0]), int(size[1])),
        mean=tuple(float(v) for v in cfg.get("mean", InputSpec().mean)),
        std=tuple(float(v) for v in cfg.get("std", InputSpec().std)),
        resize_mode=resize_mode or ("squash" if cfg.get("resize_mode") == "squash" else "shortest"),
    )
    with torch.inference_mode():
        tokenizer = open_clip.get_tokenizer(name)
        probe = model.encode_text(tokenizer(["a"]))
    info = ModelInfo(
        name=name,
        weights_id=weights_id,
        embed_dim=int(probe.shape[-1]),
        input=spec,
        context_length=int(getattr(tokenizer, "context_length", 77) or 77),
    )
    log.info("loaded open_clip %s (%s), input %s", name, weights_id[:24], spec.size)
    return LoadedModel(model, tokenizer, info)
