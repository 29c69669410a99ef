"""Oracle perception (simulation only): tile scores read from the renderer, not from CLIP.

The decision layers can then be exercised where no CLIP weights exist. Per tile
of the same grid the CLIP slicer cuts (``pipeline.grid_rows/cols/overlap`` and
its resize rule, :class:`hal.tiles.Slicer`):

- navigability from depth and segmentation: ``d`` is the ``obstacle_percentile``
  of the depths of the tile's non-floor pixels (a tile with fewer than
  ``min_obstacle_fraction`` of them is open, ``d = inf``); the score rises
  linearly from -1 at ``blocked_distance_m`` to +1 at ``open_distance_m``;
- target: a tile sees the bear when at least ``target_min_fraction`` of its
  pixels show it no farther than ``target_max_distance_m``; the score is then
  0.3 + 0.7 min(1, fraction / target_full_fraction), otherwise -0.5;
- place descriptors for the familiarity middleware: random Fourier features of
  (mean viewed point / ``descriptor_length_m``, view heading / ``descriptor_heading_rad``),
  unit vectors whose cosine approximates exp(-|difference|^2 / 2), so the same
  place seen from a similar heading is familiar and others are not.

Seeded error model (``sim.oracle``): a texture-less wall tile (pixel std below
``textureless_std``, mostly wall) is reported navigable with probability
``false_navigable_prob`` (CLIP's failure on blank walls, paper's limitations); a
frame misses a visible target with probability ``missed_target_prob``; every
score gets Gaussian noise ``score_noise_std``. Results carry ``source="oracle"``
and every log line of this module says "oracle".
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from hal.perception import Embedded, Perception, PlaceMemory
from hal.tiles import InputSpec, Slicer, tile_boxes, tile_std
from hal.types import Frame
from sim_hal.camera import RenderedView, SimCamera
from sim_hal.settings import SimSettings

log = logging.getLogger(__name__)


TARGET_SEEN_BASE = 0.3
TARGET_UNSEEN = -0.5
_ERROR_STREAM = 1
_DESCRIPTOR_STREAM = 2


@dataclass(frozen=True)
class TileTruth:
    """What the renderer says about each tile before the error model (N = rows x cols)."""

    navigability: np.ndarray  # N, [-1, 1]
    target: np.ndarray  # N, [-1, 1]
    obstacle_depth: np.ndarray  # N, metres (inf = open)
    target_fraction: np.ndarray  # N
    wall_fraction: np.ndarray  # N
    std: np.ndarray  # N, pixel std 0..255 of the slicer's tile


class Oracle:
    """Perception from a :class:`SimCamera`'s renders; one instance per mission (seeded)."""

    def __init__(
        self,
        camera: SimCamera,
        config: SimSettings | None = None,
        *,
        seed: int | None = None,
    ) -> None:
        self.camera = camera
        self.world = camera.world
        self.config = config or camera.world.config
        self.settings = self.config.sim.oracle
        pipe = self.config.pipeline
        self.rows, self.cols, self.overlap = pipe.grid_rows, pipe.grid_cols, pipe.overlap
        self.slicer = Slicer(
            self.rows, self.cols, pipe.overlap, InputSpec(resize_mode=pipe.tile_resize)
        )
        base = self.config.sim.seed if seed is None else seed
        self.rng = np.random.default_rng([base, _ERROR_STREAM])
        feat = np.random.default_rng([base, _DESCRIPTOR_STREAM])
        self._w = feat.standard_normal((self.settings.descriptor_dim, 4))
        self._b = feat.uniform(0.0, 2.0 * math.pi, self.settings.descriptor_dim)
        self.stats: Counter[str] = Counter()
        log.info(
            "oracle perception active (simulation only, seed %d): scores come from the renderer",
            base,
        )

    def _boxes(self, height: int, width: int) -> list[tuple[int, int, int, int]]:
        """The slicer's tile boxes (y0, y1, x0, x1), near row first, left first."""
        grid = tile_boxes(height, width, self.rows, self.cols, self.overlap)
        return [(int(a), int(b), int(c), int(d)) for a, b, c, d in grid]

    # -- inputs -----------------------------------------------------------------

    def view_of(self, frame: Frame | RenderedView) -> RenderedView:
        """The render behind ``frame``; a frame too old to be kept is re-rendered now."""
        if isinstance(frame, RenderedView):
            return frame
        view = self.camera.view(frame.seq)
        if view is None:
            self.stats["missing_views"] += 1
            log.warning("oracle: no render kept for frame %d; using a fresh render", frame.seq)
            fresh = self.camera.capture(frame.stamp)
            view = self.camera.view(fresh.seq)
            assert view is not None
        return view

    # -- the truth ----------------------------------------------------------------

    def truth(self, view: RenderedView) -> TileTruth:
        """Per-tile scores straight from segmentation and depth (no errors)."""
        s = self.settings
        img = view.image
        h, w = img.seg.shape
        kinds = self.world.kind_image(img.seg)
        hit = img.seg >= 0
        obstacle = hit & ~kinds["floor"]
        target = kinds["target"]
        boxes = self._boxes(h, w)
        n = len(boxes)
        nav = np.empty(n)
        tgt = np.empty(n)
        odepth = np.empty(n)
        tfrac = np.empty(n)
        wfrac = np.empty(n)
        for i, (y0, y1, x0, x1) in enumerate(boxes):
            area = float((y1 - y0) * (x1 - x0))
            obs = obstacle[y0:y1, x0:x1]
            depth = img.depth[y0:y1, x0:x1]
            if obs.sum() / area < s.min_obstacle_fraction:
                d = math.inf
            else:
                d = float(np.percentile(depth[obs], s.obstacle_percentile))
            odepth[i] = d
            span = s.open_distance_m - s.blocked_distance_m
            nav[i] = (
                1.0
                if math.isinf(d)
                else np.clip(2.0 * (d - s.blocked_distance_m) / span - 1.0, -1, 1)
            )
            t = target[y0:y1, x0:x1]
            frac = t.sum() / area
            tfrac[i] = frac
            seen = (
                frac >= s.target_min_fraction
                and float(np.median(depth[t])) <= s.target_max_distance_m
            )
            tgt[i] = (
                TARGET_SEEN_BASE
                + (1.0 - TARGET_SEEN_BASE) * min(1.0, frac / s.target_full_fraction)
                if seen
                else TARGET_UNSEEN
            )
            wfrac[i] = kinds["wall"][y0:y1, x0:x1].sum() / area
        std = tile_std(self.slicer.resize_tiles(img.rgb))
        return TileTruth(nav, tgt, odepth, tfrac, wfrac, std)

    def descriptors(self, view: RenderedView) -> np.ndarray:
        """N x D unit place descriptors, one per tile."""
        s = self.settings
        img = view.image
        h, w = img.seg.shape
        fx = (w / 2.0) / math.tan(view.hfov / 2.0)
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        c, sn = math.cos(view.yaw), math.sin(view.yaw)
        cp, sp = math.cos(view.pitch), math.sin(view.pitch)
        far = self.config.sim.far_clip_m
        feats = np.empty((len(self._boxes(h, w)), 4))
        for i, (y0, y1, x0, x1) in enumerate(self._boxes(h, w)):
            v, u = np.mgrid[y0:y1:4, x0:x1:4]
            z = img.depth[v, u].astype(np.float64)
            keep = (img.seg[v, u] >= 0) & (z < far * 0.999)
            heading = view.yaw + math.atan2(cx - (x0 + x1) / 2.0, fx)
            if keep.any():
                z, u, v = z[keep], u[keep], v[keep]
                right = (u - cx) / fx * z
                up = (cy - v) / fx * z
                fwd = z * cp + up * sp  # the level-frame forward distance of a pitched view
                px = view.eye[0] + c * fwd + sn * right
                py = view.eye[1] + sn * fwd - c * right
                point = (float(px.mean()), float(py.mean()))
            else:
                d = s.open_distance_m
                point = (view.eye[0] + d * math.cos(heading), view.eye[1] + d * math.sin(heading))
            feats[i] = (
                point[0] / s.descriptor_length_m,
                point[1] / s.descriptor_length_m,
                math.cos(heading) / s.descriptor_heading_rad,
                math.sin(heading) / s.descriptor_heading_rad,
            )
        z = np.cos(feats @ self._w.T + self._b)
        return (z / np.linalg.norm(z, axis=1, keepdims=True)).astype(np.float32)

    # -- the product ----------------------------------------------------------------

    def embedded(self, frame: Frame | RenderedView) -> Embedded:
        """Descriptors and std in the form the familiarity middleware consumes."""
        view = self.view_of(frame)
        truth = self.truth(view)
        return Embedded(
            self.descriptors(view),
            truth.std.astype(np.float32),
            self.rows,
            self.cols,
            view.stamp,
            view.seq,
        )

    def perceive(
        self, frame: Frame | RenderedView, familiarity: PlaceMemory | None = None
    ) -> Perception:
        """The oracle's :class:`Perception` of ``frame`` (``source="oracle"``).

        ``familiarity`` (e.g. :class:`rover_fw.middleware.familiarity.FamiliarityMiddleware`)
        scores and memorises the frame's place descriptors; without it the grid is 0.
        """
        view = self.view_of(frame)
        truth = self.truth(view)
        nav, tgt = self._errors(truth)
        grid = (self.rows, self.cols)
        if familiarity is not None:
            emb = Embedded(
                self.descriptors(view), truth.std.astype(np.float32), *grid, view.stamp, view.seq
            )
            fam = np.asarray(familiarity.score(emb), dtype=np.float32)
        else:
            fam = np.zeros(grid, dtype=np.float32)
        self.stats["frames"] += 1
        return Perception(
            navigability=nav.reshape(grid).astype(np.float32),
            target=tgt.reshape(grid).astype(np.float32),
            familiarity=fam,
            std=truth.std.reshape(grid).astype(np.float32),
            stamp=view.stamp,
            seq=view.seq,
            source="oracle",
        )

    def _errors(self, truth: TileTruth) -> tuple[np.ndarray, np.ndarray]:
        """Apply the seeded error model; draws the same amount of randomness every frame."""
        s = self.settings
        n = truth.navigability.size
        u_false = self.rng.uniform(size=n)
        false_value = self.rng.uniform(0.3, 0.8, size=n)
        u_miss = self.rng.uniform()
        noise = self.rng.standard_normal((2, n)) * s.score_noise_std
        nav = truth.navigability.copy()
        tgt = truth.target.copy()
        blank_wall = (truth.std < s.textureless_std) & (truth.wall_fraction > 0.5)
        flip = blank_wall & (u_false < s.false_navigable_prob)
        if flip.any():
            nav[flip] = false_value[flip]
            self.stats["false_navigable_tiles"] += int(flip.sum())
        if (tgt > 0).any() and u_miss < s.missed_target_prob:
            tgt[:] = TARGET_UNSEEN
            self.stats["missed_target_frames"] += 1
        return np.clip(nav + noise[0], -1, 1), np.clip(tgt + noise[1], -1, 1)
