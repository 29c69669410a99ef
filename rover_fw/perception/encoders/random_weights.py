"""Random-weight open_clip checkpoints, for tests and benchmarks where no CLIP weights exist.

The checkpoint is an ordinary ``state_dict`` file, so it is loaded through the very
path a user's ``--weights PATH`` takes. Imports torch.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import open_clip
import torch

from rover_fw.perception.encoders.open_clip_loader import check_model_name, register_model_config

#: A 2-layer ViT (width 64, 64 px input) and text transformer, embed dim 64: milliseconds a batch.
TINY_MODEL = "rover-tiny"
TINY_CONFIG: dict[str, Any] = {
    "embed_dim": 64,
    "vision_cfg": {"image_size": 64, "layers": 2, "width": 64, "head_width": 32, "patch_size": 16},
    "text_cfg": {"context_length": 77, "vocab_size": 49408, "width": 64, "heads": 2, "layers": 2},
}


def write_model_config(
    directory: Path, name: str = TINY_MODEL, config: dict[str, Any] | None = None
) -> Path:
    """Write an open_clip model JSON named ``name`` (open_clip names models by file stem)."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name}.json"
    path.write_text(json.dumps(config or TINY_CONFIG, indent=2), encoding="utf-8")
    return path


def make_random_checkpoint(
    model: str, path: Path, model_config_file: Path | None = None, seed: int = 0
) -> Path:
    """Save the randomly initialised ``model`` as a state_dict checkpoint at ``path``."""
    register_model_config(model, model_config_file)
    check_model_name(model)
    torch.manual_seed(seed)
    net = open_clip.create_model(model, pretrained=None)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(net.state_dict(), path)
    return path
