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
- place descriptors for the familiarity middleware: every ``descriptor_stride_px``-th
  pixel that hit something is placed in the world from its depth and the camera
  pose and keyed by (the ``descriptor_cell_m`` map cell it lands on, its segment
  id); the tile's key counts are feature-hashed (seeded buckets and signs) into a
  ``descriptor_dim`` unit vector, a sketch of the histogram whose cosine with
  another tile's is about that of the two histograms (plus noise of about
  1/sqrt(dim)): views of the same place are alike, other places are not. A tile
  that hit nothing is the zero vector (never memorised).

Ground truth (:mod:`sim_hal.seen_cells`, docs/sim.md): a tile looks at a seen place
when a tile of a frame at least ``truth_gap_s`` earlier saw nearly the same
``truth_cell_m`` map cells (histogram cosine at least ``truth_min_cosine``);
:meth:`Oracle.familiarity_truth` rates the middleware's scores against that (ROC
AUC) over the frames perceived with a familiarity memory.

Seeded error model (``sim.oracle``): a texture-less wall tile (pixel std below
``textureless_std``, mostly wall) is reported navigable, at a score in [0.3, 0.8),
when the patch of wall it shows is one of the ``false_navigable_prob`` share that
CLIP gets wrong (CLIP's failure on blank walls, paper's limitations). The patch is
the ``descriptor_cell_m`` map cell most of the tile's wall pixels land on, and the
draw is a seeded hash of it, so the same wall is misjudged in every frame that
shows it, as CLIP misjudges the same view every time (drawn per frame, it flickered
between -1 and +0.7 at 10 Hz and the mixer lunged at each flicker: 6 kill-switch
halts per 10 m on the paper's scene). A frame misses a visible target with
probability ``missed_target_prob``; every score gets Gaussian noise
``score_noise_std``. Results carry ``source="oracle"`` and every log line of this
module says "oracle".
"""

from __future__ import annotations

import functools
import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hal.perception import Embedded, Perception, PlaceMemory
from hal.tiles import InputSpec, Slicer, tile_boxes, tile_std
from hal.types import Frame
from sim_hal.camera import RenderedView, SimCamera
from sim_hal.seen_cells import CellGrid, SeenViews, roc_auc
from sim_hal.settings import SimSettings

log = logging.getLogger(__name__)


TARGET_SEEN_BASE = 0.3
TARGET_UNSEEN = -0.5
_ERROR_STREAM = 1
_DESCRIPTOR_STREAM = 2
_HASHES = 4  # buckets per key: two keys sharing one bucket add 1/4 of the noise one would


def _mix(h: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser: uint64 keys to well-spread hashes (arrays wrap silently)."""
    h = (h ^ (h >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    h = (h ^ (h >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return h ^ (h >> np.uint64(31))


@dataclass(frozen=True)
class TileTruth:
    """What the renderer says about each tile before the error model (N = rows x cols)."""

    navigability: np.ndarray  # N, [-1, 1]
    target: np.ndarray  # N, [-1, 1]
    obstacle_depth: np.ndarray  # N, metres (inf = open)
    target_fraction: np.ndarray  # N
    wall_fraction: np.ndarray  # N
    std: np.ndarray  # N, pixel std 0..255 of the slicer's tile


@dataclass(frozen=True)
class ViewPoints:
    """The world points of a view's sampled pixels that hit something."""

    x: np.ndarray  # M, metres
    y: np.ndarray  # M
    seg: np.ndarray  # M, body id
    tiles: list[np.ndarray]  # per tile, indices of its points (tiles overlap)


@dataclass(frozen=True)
class FamiliarityTruth:
    """The middleware's familiarity scores against the simulator's seen views, so far."""

    auc: float  # NaN until both seen and unseen tiles were scored
    tiles: int
    seen: int  # tiles on seen places
    mean_seen: float  # mean score of those (NaN when none)
    mean_unseen: float

    def describe(self) -> str:
        """The counts and mean scores behind the AUC, for the mission report."""
        return (
            f"{self.tiles} tiles, {self.seen} on seen places; "
            f"mean score {self.mean_seen:.2f} seen, {self.mean_unseen:.2f} unseen"
        )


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
        self._salt = feat.integers(0, 2**63, size=_HASHES + 1, dtype=np.uint64)
        self._error_salt = self.rng.integers(0, 2**63, dtype=np.uint64)
        self.cells = CellGrid(self.world.grid, self.settings.descriptor_cell_m)
        self.seen = SeenViews(
            CellGrid(self.world.grid, self.settings.truth_cell_m),
            round(self.settings.truth_gap_s * camera.rate_hz),
            self.settings.truth_min_cosine,
        )
        self._scores: list[np.ndarray] = []
        self._labels: list[np.ndarray] = []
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

    def points(self, view: RenderedView) -> ViewPoints:
        """Where the view's sampled pixels land in the world (far-plane pixels dropped)."""
        img = view.image
        h, w = img.seg.shape
        fx = (w / 2.0) / math.tan(view.hfov / 2.0)
        cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
        stride = self.settings.descriptor_stride_px
        v, u = np.mgrid[stride // 2 : h : stride, stride // 2 : w : stride]
        z = img.depth[v, u].astype(np.float64)
        seg = img.seg[v, u]
        keep = (seg >= 0) & (z < self.config.sim.far_clip_m * 0.999)
        z, u, v, seg = z[keep], u[keep], v[keep], seg[keep]
        right = (u - cx) / fx * z
        up = (cy - v) / fx * z
        fwd = z * math.cos(view.pitch) + up * math.sin(view.pitch)  # level-frame forward
        c, sn = math.cos(view.yaw), math.sin(view.yaw)
        x = view.eye[0] + c * fwd + sn * right
        y = view.eye[1] + sn * fwd - c * right
        tiles = [
            np.flatnonzero((v >= y0) & (v < y1) & (u >= x0) & (u < x1))
            for y0, y1, x0, x1 in self._boxes(h, w)
        ]
        return ViewPoints(x, y, seg, tiles)

    def descriptors(self, view: RenderedView, points: ViewPoints | None = None) -> np.ndarray:
        """N x D unit place descriptors, one per tile (zero for a tile that hit nothing)."""
        pts = self.points(view) if points is None else points
        dim = self.settings.descriptor_dim
        keys = _mix(self.cells.flat(pts.x, pts.y).astype(np.uint64) ^ self._salt[0])
        keys ^= pts.seg.astype(np.uint64)
        out = np.zeros((len(pts.tiles), dim), dtype=np.float64)
        for i, idx in enumerate(pts.tiles):
            unique, counts = np.unique(keys[idx], return_counts=True)
            for salt in self._salt[1:]:
                hashed = _mix(unique ^ salt)
                sign = np.where(hashed >> np.uint64(63), 1.0, -1.0)
                bucket = (hashed % np.uint64(dim)).astype(np.int64)
                out[i] += np.bincount(bucket, sign * counts, dim)
        norm = np.linalg.norm(out, axis=1, keepdims=True)
        return (out / np.where(norm > 0, norm, 1.0)).astype(np.float32)

    def _observe(self, view: RenderedView, points: ViewPoints, scores: np.ndarray) -> None:
        """Label each tile seen/unseen against earlier frames, keep its score, keep its view."""
        flat = self.seen.cells.flat(points.x, points.y)
        views = self.seen.views([flat[idx] for idx in points.tiles])
        self._scores.append(scores.ravel().astype(np.float64))
        self._labels.append(self.seen.seen(views, view.seq))
        self.seen.add(views, view.seq)

    def familiarity_truth(self) -> FamiliarityTruth:
        """ROC AUC (and mean scores) of the familiarity scores against the seen views so far."""
        if not self._scores:
            return FamiliarityTruth(math.nan, 0, 0, math.nan, math.nan)
        scores, labels = np.concatenate(self._scores), np.concatenate(self._labels)
        seen = int(labels.sum())
        return FamiliarityTruth(
            roc_auc(scores, labels),
            int(labels.size),
            seen,
            float(scores[labels].mean()) if seen else math.nan,
            float(scores[~labels].mean()) if seen < labels.size else math.nan,
        )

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
        points = functools.cache(functools.partial(self.points, view))  # only when needed
        nav, tgt = self._errors(truth, points)
        grid = (self.rows, self.cols)
        if familiarity is not None:
            emb = Embedded(
                self.descriptors(view, points()),
                truth.std.astype(np.float32),
                *grid,
                view.stamp,
                view.seq,
            )
            fam = np.asarray(familiarity.score(emb), dtype=np.float32)
            self._observe(view, points(), fam)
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

    def _wall_patches(self, points: ViewPoints) -> np.ndarray:
        """Per tile, a uniform [0, 1) draw keyed by the wall cell most of its pixels show.

        -1 where the tile shows no wall. Ties between cells go to the smaller key.
        """
        walls = self.world.kind_mask(points.seg, "wall")
        keys = self.cells.flat(points.x, points.y).astype(np.uint64)
        out = np.full(len(points.tiles), -1.0)
        for i, idx in enumerate(points.tiles):
            cells = keys[idx[walls[idx]]]
            if cells.size:
                unique, counts = np.unique(cells, return_counts=True)
                key = unique[int(np.argmax(counts))]
                draw = _mix(np.asarray([key ^ self._salt[0]]) ^ self._error_salt)
                out[i] = float(draw[0]) / 2.0**64
        return out

    def _errors(
        self, truth: TileTruth, points: Callable[[], ViewPoints]
    ) -> tuple[np.ndarray, np.ndarray]:
        """Apply the seeded error model; the per-frame draws are the same amount every frame.

        ``points`` gives the view's world points, computed only for a blank wall.
        """
        s = self.settings
        n = truth.navigability.size
        u_miss = self.rng.uniform()
        noise = self.rng.standard_normal((2, n)) * s.score_noise_std
        nav = truth.navigability.copy()
        tgt = truth.target.copy()
        blank_wall = (truth.std < s.textureless_std) & (truth.wall_fraction > 0.5)
        if blank_wall.any() and s.false_navigable_prob > 0:
            patch = self._wall_patches(points())
            flip = blank_wall & (patch >= 0) & (patch < s.false_navigable_prob)
            if flip.any():
                # the draw below the probability, rescaled, sets the wrong score: [0.3, 0.8)
                nav[flip] = 0.3 + 0.5 * patch[flip] / s.false_navigable_prob
                self.stats["false_navigable_tiles"] += int(flip.sum())
        if (tgt > 0).any() and u_miss < s.missed_target_prob:
            tgt[:] = TARGET_UNSEEN
            self.stats["missed_target_frames"] += 1
        return np.clip(nav + noise[0], -1, 1), np.clip(tgt + noise[1], -1, 1)
