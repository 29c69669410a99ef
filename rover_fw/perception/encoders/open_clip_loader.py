"""Build an open_clip model from a name plus a pretrained tag or a local checkpoint (torch).

Shared by the torch backend and ``rover-fw model export``, so the weights a user
exports are loaded exactly as the torch rover loads them. Imports torch: only the
torch backend and the exporter may import this module.
"""

from __future__ import annotations

import difflib
import json
import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import open_clip
import torch
from open_clip.constants import HF_SAFE_WEIGHTS_NAME, HF_WEIGHTS_NAME

from hal.tiles import InputSpec, ResizeMode
from rover_fw.perception.encoders.base import ModelInfo, WeightsError, file_sha256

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


def cached_pretrained(name: str, tag: str) -> tuple[Path, dict[str, Any]]:
    """The hub-cache file of open_clip's ``name``/``tag`` and its pretrained config.

    Only the cache is consulted, never the network: an offline rover must not stall
    on download retries at start-up, and a missing file is an error saying what to do.
    """
    cfg = open_clip.get_pretrained_cfg(name, tag)
    if not cfg:
        known = ", ".join(open_clip.list_pretrained_tags_by_model(name)) or "none"
        raise WeightsError(f"unknown pretrained tag {tag!r} for model {name} (known: {known})")
    looked: list[str] = []
    hub = cfg.get("hf_hub", "")
    if hub:
        from huggingface_hub import try_to_load_from_cache  # noqa: PLC0415 - clip extra

        repo, _, filename = hub.rpartition("/")  # "org/model/" means open_clip's default names
        names = [filename] if filename else [HF_SAFE_WEIGHTS_NAME, HF_WEIGHTS_NAME]
        if filename.endswith(".bin"):
            names.insert(0, filename.removesuffix(".bin") + ".safetensors")
        for fname in names:
            found = try_to_load_from_cache(repo, fname)
            looked.append(f"{repo}/{fname}")
            if isinstance(found, str):
                return Path(found), cfg
    url = cfg.get("url", "")
    if url:
        path = Path("~/.cache/clip").expanduser() / os.path.basename(url)
        looked.append(str(path))
        if path.is_file():
            return path, cfg
    raise WeightsError(
        f"pretrained weights {name}/{tag} are not in the hub cache (looked for "
        f"{', '.join(looked)}); fetch them once where a network exists "
        f"(open_clip.create_model({name!r}, pretrained={tag!r})), or on an offline rover "
        "pass --weights PATH"
    )


def _create(name: str, pretrained: str | None, weights: str | None) -> tuple[Any, str]:
    extra: dict[str, Any] = {}
    if weights is None:
        if pretrained is None:
            raise WeightsError(f"model {name}: give a pretrained tag or a weights file (--weights)")
        path, cfg = cached_pretrained(name, pretrained)
        extra["force_quick_gelu"] = bool(cfg.get("quick_gelu", False))
        extra["force_preprocess_cfg"] = {
            k: cfg[k] for k in ("mean", "std", "interpolation", "resize_mode") if k in cfg
        }
        what = f"the hub-cache file of {name}/{pretrained}"
    else:
        path = Path(weights).expanduser()
        if not path.is_file():
            raise WeightsError(
                f"{path}: no such weights file (expected an open_clip checkpoint for {name})"
            )
        what = "a usable checkpoint"
    try:  # a file path as ``pretrained`` is open_clip's own local-checkpoint route
        model = open_clip.create_model(name, pretrained=str(path), weights_only=True, **extra)
    except Exception as exc:  # torch/safetensors raise many types for a bad file
        detail = " ".join(str(exc).split())[:300]
        raise WeightsError(
            f"{path}: not {what} for model {name}: {type(exc).__name__}: {detail}"
        ) from None
    return model, file_sha256(path)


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
