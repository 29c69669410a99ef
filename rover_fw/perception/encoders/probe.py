"""Fixed synthetic camera frames: the agreement probe every backend is checked on.

Without real CLIP weights or camera data here, a backend's numeric variant (int8,
bf16, fp16) is accepted only when its tile embeddings agree with torch fp32 on the
same 24 tiles (4 frames x 2 x 3): the export stores torch's embeddings of them
(:data:`REFERENCE_FILE`) so that a rover without torch can check a variant on its own
CPU, where int8 kernels differ (VNNI/AMX against AVX2 saturating sums). Static int8
is calibrated on other frames of the same family (:data:`CALIBRATION_SEEDS`), so the
check is not run on the data the quantiser saw.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from hal.tiles import InputSpec, Slicer
from hal.types import Frame

PROBE_SEEDS = (0, 1, 2, 3)
CALIBRATION_SEEDS = (10, 11, 12, 13)
REFERENCE_FILE = "probe.npz"


def camera_frame(seed: int = 0, height: int = 480, width: int = 640) -> np.ndarray:
    """A frame with structure at several scales (floor gradient, blobs, edges, noise)."""
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:height, 0:width].astype(np.float32)
    img = np.stack([60 + 0.3 * yy + 40 * np.sin(xx / (20 + 9 * c)) for c in range(3)], -1)
    for _ in range(12):
        x, y, r = rng.integers(0, width), rng.integers(0, height), rng.integers(10, 80)
        cv2.circle(img, (int(x), int(y)), int(r), rng.uniform(0, 255, 3).tolist(), -1)
    img += cv2.GaussianBlur(rng.normal(0, 25, img.shape).astype(np.float32), (0, 0), 1.5)
    return np.clip(img, 0, 255).astype(np.uint8)


def probe_batches(spec: InputSpec, seeds: tuple[int, ...] = PROBE_SEEDS) -> list[np.ndarray]:
    """One 6-tile encoder batch (the default 2 x 3 grid) per seed's frame."""
    slicer = Slicer(spec=spec)
    return [slicer.slice(Frame(camera_frame(seed), 0.0)).batch for seed in seeds]


def min_cosine(a: np.ndarray, b: np.ndarray) -> float:
    """Smallest row-wise cosine of two N x D arrays (rows need not be unit length)."""
    a = a / np.maximum(np.linalg.norm(a, axis=1, keepdims=True), 1e-12)
    b = b / np.maximum(np.linalg.norm(b, axis=1, keepdims=True), 1e-12)
    return float((a * b).sum(axis=1).min())


def save_reference(path: Path, embeddings: np.ndarray) -> None:
    """Write torch fp32's embeddings of the probe tiles (export time)."""
    np.savez(path, embeddings=np.asarray(embeddings, np.float32), seeds=np.array(PROBE_SEEDS))


def load_reference(path: Path) -> np.ndarray | None:
    """The stored probe embeddings, or None for an export made before they were written."""
    if not path.is_file():
        return None
    with np.load(path) as data:
        if tuple(data["seeds"].tolist()) != PROBE_SEEDS:
            return None
        return np.asarray(data["embeddings"], np.float32)
