"""Frame slicer: one camera frame -> an N x 3 x H x W encoder batch plus per-tile std.

The grid is rows x cols with tile row 0 the *near* band (bottom of the image) and
column 0 the left, the order of every score grid in :class:`Perception`. Tiles are
widened so neighbours share ``overlap`` of a tile's extent along their common axis
(appendix "Frame Slicing Strategies": about 20% shared area keeps context on
feature-poor surfaces). Each tile is resized from a view of the frame into one
preallocated uint8 array following open_clip's inference transform (resize the
short side, then centre crop), so the frame itself is never copied; the colour
order is taken care of while normalising (no RGB copy of a BGR frame).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from hal.types import ColorOrder, Frame

ResizeMode = Literal["shortest", "squash"]

#: open_clip's OPENAI_DATASET_MEAN / _STD, the normalisation of every OpenAI-style CLIP.
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


class SlicerError(ValueError):
    """A frame or grid that cannot be sliced, with what is wrong."""


@dataclass(frozen=True)
class InputSpec:
    """What the vision tower expects: input size (H, W), normalisation and resize rule.

    ``shortest`` is open_clip's inference transform (resize the short side, centre
    crop); ``squash`` resizes the whole tile to the input size, keeping every pixel.
    """

    size: tuple[int, int] = (224, 224)
    mean: tuple[float, float, float] = CLIP_MEAN
    std: tuple[float, float, float] = CLIP_STD
    resize_mode: ResizeMode = "shortest"


@dataclass(frozen=True)
class Tiles:
    """One sliced frame: the encoder batch and per-tile pixel std (0..255)."""

    batch: np.ndarray  # N x 3 x H x W float32, normalised
    std: np.ndarray  # N float32
    rows: int
    cols: int
    stamp: float
    seq: int


def _spans(length: int, count: int, overlap: float) -> list[tuple[int, int]]:
    """Start/end pixel of ``count`` equal spans covering ``length`` with ``overlap`` shared.

    Tile extent t and stride s satisfy t + (count - 1) s = length and s = (1 - overlap) t.
    """
    extent = length / (1.0 + (count - 1) * (1.0 - overlap))
    stride = extent * (1.0 - overlap)
    spans = []
    for k in range(count):
        start = round(k * stride)
        end = length if k == count - 1 else min(length, round(k * stride + extent))
        spans.append((start, end))
    return spans


def tile_boxes(height: int, width: int, rows: int, cols: int, overlap: float) -> np.ndarray:
    """Boxes (y0, y1, x0, x1) of the grid tiles in score order: near row first, left first."""
    if rows < 1 or cols < 1:
        raise SlicerError(f"grid must be at least 1x1, got {rows}x{cols}")
    if not 0.0 <= overlap < 0.9:
        raise SlicerError(f"overlap {overlap} outside [0, 0.9)")
    ys = _spans(height, rows, overlap)
    xs = _spans(width, cols, overlap)
    boxes = []
    for r in range(rows):
        y0, y1 = ys[rows - 1 - r]  # row 0 = near = bottom band of the image
        for x0, x1 in xs:
            if y1 - y0 < 2 or x1 - x0 < 2:
                raise SlicerError(
                    f"frame {width}x{height} too small for a {rows}x{cols} grid "
                    f"(tile {x1 - x0}x{y1 - y0} px)"
                )
            boxes.append((y0, y1, x0, x1))
    return np.asarray(boxes, dtype=np.int64)


def resize_plan(tile_h: int, tile_w: int, size: tuple[int, int]) -> tuple[int, int, int, int]:
    """open_clip's ``shortest`` rule for one tile: (resized h, w, crop top, left).

    torchvision's Resize(short side) + CenterCrop, done in that order (resize, then
    crop) so the sub-pixel alignment matches open_clip's own transform exactly.
    """
    h_in, w_in = size
    if h_in / tile_h >= w_in / tile_w:  # height is the short side relative to the input
        new_h, new_w = h_in, max(w_in, int(h_in * tile_w / tile_h))
    else:
        new_h, new_w = max(h_in, int(w_in * tile_h / tile_w)), w_in
    return new_h, new_w, round((new_h - h_in) / 2.0), round((new_w - w_in) / 2.0)


def tile_std(tiles: np.ndarray) -> np.ndarray:
    """Std of all pixel values (every channel) of each N x H x W x 3 tile, 0..255 scale.

    From per-channel moments (cv2.meanStdDev), so no float copy of the tiles is made:
    var = mean_c(var_c + mean_c^2) - mean_c(mean_c)^2 (channels have equal counts).
    """
    out = np.empty(len(tiles), dtype=np.float32)
    for i, tile in enumerate(tiles):
        mean, std = cv2.meanStdDev(tile)
        m, v = mean.ravel(), std.ravel() ** 2
        out[i] = np.sqrt(max(float(np.mean(v + m * m) - np.mean(m) ** 2), 0.0))
    return out


class Slicer:
    """Cuts frames into the encoder batch; geometry is cached per frame size."""

    def __init__(
        self,
        rows: int = 2,
        cols: int = 3,
        overlap: float = 0.2,
        spec: InputSpec | None = None,
    ) -> None:
        self.rows = rows
        self.cols = cols
        self.overlap = overlap
        self.spec = spec or InputSpec()
        tile_boxes(64, 64, rows, cols, overlap)  # validate the grid now, not on the first frame
        mean = np.asarray(self.spec.mean, dtype=np.float32)
        std = np.asarray(self.spec.std, dtype=np.float32)
        self._scale = (1.0 / (255.0 * std)).astype(np.float32)
        self._offset = (mean / std).astype(np.float32)
        self._plans: dict[tuple[int, int], list[tuple[int, ...]]] = {}

    @property
    def count(self) -> int:
        return self.rows * self.cols

    def plan(self, height: int, width: int) -> list[tuple[int, ...]]:
        """Per tile: source box (y0, y1, x0, x1), resized (h, w) and crop (top, left)."""
        key = (height, width)
        if key not in self._plans:
            h_in, w_in = self.spec.size
            plans = []
            for box in tile_boxes(height, width, self.rows, self.cols, self.overlap):
                y0, y1, x0, x1 = (int(v) for v in box)
                if self.spec.resize_mode == "shortest":
                    rh, rw, top, left = resize_plan(y1 - y0, x1 - x0, self.spec.size)
                else:
                    rh, rw, top, left = h_in, w_in, 0, 0
                plans.append((y0, y1, x0, x1, rh, rw, top, left))
            self._plans[key] = plans
        return self._plans[key]

    def resize_tiles(self, image: np.ndarray) -> np.ndarray:
        """N x H x W x 3 uint8 tiles in the image's own channel order."""
        if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
            raise SlicerError(f"image must be HxWx3 uint8, got {image.shape} {image.dtype}")
        h, w = self.spec.size
        out = np.empty((self.count, h, w, 3), dtype=np.uint8)
        for i, (y0, y1, x0, x1, rh, rw, top, left) in enumerate(
            self.plan(image.shape[0], image.shape[1])
        ):
            view = image[y0:y1, x0:x1]  # a view: the frame is never copied
            shrink = (y1 - y0) > rh or (x1 - x0) > rw
            interp = cv2.INTER_AREA if shrink else cv2.INTER_CUBIC
            if (rh, rw) == (h, w):
                cv2.resize(view, (w, h), dst=out[i], interpolation=interp)
            else:
                resized = cv2.resize(view, (rw, rh), interpolation=interp)
                out[i] = resized[top : top + h, left : left + w]
        return out

    def normalise(self, tiles: np.ndarray, color_order: ColorOrder) -> np.ndarray:
        """N x 3 x H x W float32 in RGB order, ``(x / 255 - mean) / std`` per channel."""
        n, h, w, _ = tiles.shape
        batch = np.empty((n, 3, h, w), dtype=np.float32)
        order = (0, 1, 2) if color_order is ColorOrder.RGB else (2, 1, 0)
        for c, src in enumerate(order):
            np.multiply(tiles[..., src], self._scale[c], out=batch[:, c], casting="unsafe")
            batch[:, c] -= self._offset[c]
        return batch

    def slice(self, frame: Frame) -> Tiles:
        """The encoder batch of ``frame`` and the std (0..255) of each tile's pixels."""
        tiles = self.resize_tiles(frame.image)
        std = tile_std(tiles)
        batch = self.normalise(tiles, ColorOrder(frame.color_order))
        return Tiles(batch, std, self.rows, self.cols, frame.stamp, frame.seq)
