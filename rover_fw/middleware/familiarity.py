"""Familiarity: a bounded, decaying memory of places seen, as tile embeddings only.

Each place j holds a vector v_j (a merge of tile embeddings), a merge count c_j
and the time t_j it was last seen. With u_j = v_j / |v_j| and, for a frame at
time t, s_ij = e_i . u_j over the places that existed *before* this frame:

- strength      a_j = 2 ** (-(t - t_j) / half_life)           (1 without decay)
- settled       m_j = 1 once place j was first memorised at least ``settle_s`` ago, else 0
- score         f_i = max_j m_j a_j * clip((s_ij - floor) / (threshold - floor), 0, 1)
- known         tile i is known when max_j s_ij >= threshold; j* = argmax_j s_ij
- merge (count, the paper's average over s = c_j views)
                v_j* <- c/(c+1) * v_j* + 1/(c+1) * e_i,   c_j* <- c_j* + 1
- merge (rolling, decay factor lambda)
                v_j* <- (1 - lambda) * v_j* + lambda * e_i
- otherwise tile i becomes a new place (v = e_i, c = 1); t_j <- t for every place touched.

Tiles of one frame never match each other: all tiles are compared with the
database as it was before the frame, then merged/inserted. Places not yet settled
are merged into but do not score: the frame 0.1 s before shows nearly the same view,
and scoring against it made every tile familiar all the time, so the memory stopped
telling explored from unexplored (seen in simulation, where familiarity was ~1 on
almost every tile). Familiar means "explored before", not "seen a moment ago". Tiles with pixel std
below ``min_std`` (blank walls look alike everywhere) are scored but not
memorised. Places whose strength fell below ``min_strength`` are forgotten, and
at ``capacity`` the weakest place makes room: long missions do not saturate (the
paper's stated limitation). :meth:`reset` starts a mission; :meth:`save` /
:meth:`load` keep the memory in an ``.npz`` (vectors and counters, no images).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np

from hal.perception import Embedded
from rover_fw.config.schema import Familiarity
from rover_fw.middleware.base import Middleware, cosines

MergeStrategy = Literal["count", "rolling"]
FORMAT = 1


class FamiliarityError(ValueError):
    """An unusable familiarity database file, naming the file and the problem."""


@dataclass(frozen=True)
class FamiliaritySettings:
    """Parameters of the memory (mirrors the ``familiarity`` config section)."""

    threshold: float = 0.85
    floor: float = 0.7
    merge: MergeStrategy = "count"
    rolling_lambda: float = 0.2
    capacity: int = 512
    half_life_s: float | None = 300.0
    min_strength: float = 0.05
    min_std: float = 4.0
    settle_s: float = 3.0

    def __post_init__(self) -> None:
        if not self.floor < self.threshold:
            raise ValueError(f"floor {self.floor} must be below threshold {self.threshold}")
        if self.merge not in ("count", "rolling"):
            raise ValueError(f"merge must be count or rolling, got {self.merge!r}")
        if not 0 < self.rolling_lambda <= 1:
            raise ValueError(f"rolling_lambda {self.rolling_lambda} outside (0, 1]")
        if self.capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {self.capacity}")

    @classmethod
    def from_config(cls, section: Familiarity) -> FamiliaritySettings:
        """The settings of the config's ``familiarity`` section."""
        return cls(**section.model_dump())


class FamiliarityMiddleware(Middleware):
    """The familiarity database; :meth:`score` rates a frame and then memorises it."""

    def __init__(self, dim: int, settings: FamiliaritySettings | None = None) -> None:
        self.dim = dim
        self.settings = settings or FamiliaritySettings()
        cap = self.settings.capacity
        self._vectors = np.zeros((cap, dim), dtype=np.float32)
        self._units = np.zeros((cap, dim), dtype=np.float32)
        self._counts = np.zeros(cap, dtype=np.int64)
        self._seen = np.zeros(cap, dtype=np.float64)
        self._born = np.zeros(cap, dtype=np.float64)  # when each place was first memorised
        self.size = 0
        self.evicted = 0
        self.forgotten = 0

    # --- state -----------------------------------------------------------------
    def reset(self) -> None:
        """Forget every place (a new mission)."""
        self.size = 0
        self.evicted = 0
        self.forgotten = 0

    @property
    def vectors(self) -> np.ndarray:
        return self._vectors[: self.size]

    @property
    def counts(self) -> np.ndarray:
        return self._counts[: self.size]

    def strengths(self, now: float) -> np.ndarray:
        """a_j at time ``now`` for every place."""
        half = self.settings.half_life_s
        if half is None:
            return np.ones(self.size)
        age = np.maximum(now - self._seen[: self.size], 0.0)
        return np.exp2(-age / half)

    # --- scoring ---------------------------------------------------------------
    def similarities(self, embeddings: np.ndarray) -> np.ndarray:
        """N x K cosine of each tile to each place."""
        return cosines(embeddings, self._units[: self.size])

    def query(self, frame: Embedded) -> np.ndarray:
        """The rows x cols familiarity of ``frame`` without memorising it."""
        return frame.grid(self._query(frame)[0])

    def _query(self, frame: Embedded) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = frame.embeddings.shape[0]
        if self.size == 0:
            return np.zeros(n, np.float32), np.full(n, -1), np.full(n, -np.inf)
        s = self.similarities(frame.embeddings)
        st = self.settings
        ramp = np.clip((s - st.floor) / (st.threshold - st.floor), 0.0, 1.0)
        settled = self._born[: self.size] <= frame.stamp - st.settle_s
        weight = np.where(settled, self.strengths(frame.stamp), 0.0)
        scores = (ramp * weight[None, :]).max(axis=1)
        best = s.argmax(axis=1)
        return scores.astype(np.float32), best, s[np.arange(n), best]

    def score(self, frame: Embedded) -> np.ndarray:
        if frame.embeddings.shape[1] != self.dim:
            raise ValueError(f"embeddings have D={frame.embeddings.shape[1]}, memory D={self.dim}")
        self._forget(frame.stamp)
        scores, best, best_sim = self._query(frame)
        self._update(frame, best, best_sim)
        return frame.grid(scores)

    # --- update ----------------------------------------------------------------
    def _update(self, frame: Embedded, best: np.ndarray, best_sim: np.ndarray) -> None:
        """Merge known tiles, then insert the rest (indices stay valid: merges come first)."""
        st = self.settings
        memorable = (frame.std >= st.min_std) & np.isfinite(frame.embeddings).all(axis=1)
        memorable &= np.linalg.norm(frame.embeddings, axis=1) > 0.5  # zeroed (bad) tiles
        known = memorable & (best_sim >= st.threshold)
        for i in np.flatnonzero(known):
            self._merge(int(best[i]), frame.embeddings[i], frame.stamp)
        for i in np.flatnonzero(memorable & ~known):
            self._insert(frame.embeddings[i], frame.stamp)

    def _merge(self, j: int, emb: np.ndarray, now: float) -> None:
        c = float(self._counts[j])
        if self.settings.merge == "count":
            self._vectors[j] = (c / (c + 1.0)) * self._vectors[j] + (1.0 / (c + 1.0)) * emb
        else:
            lam = self.settings.rolling_lambda
            self._vectors[j] = (1.0 - lam) * self._vectors[j] + lam * emb
        self._counts[j] += 1
        self._seen[j] = now
        self._units[j] = self._vectors[j] / max(float(np.linalg.norm(self._vectors[j])), 1e-12)

    def _insert(self, emb: np.ndarray, now: float) -> None:
        if self.size == self.settings.capacity:
            weakest = int(np.argmin(self._seen[: self.size]))  # lowest strength = oldest sighting
            self._remove(weakest)
            self.evicted += 1
        j = self.size
        self._vectors[j] = emb
        self._units[j] = emb / max(float(np.linalg.norm(emb)), 1e-12)
        self._counts[j] = 1
        self._seen[j] = now
        self._born[j] = now
        self.size += 1

    def _forget(self, now: float) -> None:
        if self.settings.half_life_s is None or self.size == 0:
            return
        weak = np.flatnonzero(self.strengths(now) < self.settings.min_strength)
        for j in weak[::-1].tolist():  # from the end, so swapped-in entries are already checked
            self._remove(j)
            self.forgotten += 1

    def _remove(self, j: int) -> None:
        last = self.size - 1
        if j != last:
            for arr in (self._vectors, self._units, self._counts, self._seen, self._born):
                arr[j] = arr[last]
        self.size -= 1

    # --- persistence -----------------------------------------------------------
    def save(self, path: str | Path, model_id: str = "") -> None:
        """Write the memory (vectors, counts, last-seen times, settings) to ``path`` (.npz)."""
        st = self.settings
        np.savez(
            Path(path),
            format=np.array(FORMAT),
            model_id=np.array(model_id),
            vectors=self.vectors,
            counts=self.counts,
            seen=self._seen[: self.size],
            threshold=np.array(st.threshold),
            merge=np.array(st.merge),
        )

    @classmethod
    def load(
        cls,
        path: str | Path,
        settings: FamiliaritySettings | None = None,
        model_id: str | None = None,
    ) -> FamiliarityMiddleware:
        """Read a memory written by :meth:`save`; ``model_id`` must match when given."""
        p = Path(path)
        try:
            with np.load(p, allow_pickle=False) as data:
                fmt = int(data["format"])
                saved_model = str(data["model_id"])
                vectors = data["vectors"].astype(np.float32)
                counts = data["counts"].astype(np.int64)
                seen = data["seen"].astype(np.float64)
        except FileNotFoundError:
            raise FamiliarityError(f"{p}: no such familiarity database") from None
        except Exception as exc:  # zipfile.BadZipFile, KeyError, ValueError, OSError
            raise FamiliarityError(f"{p}: not a familiarity database: {exc}") from None
        if fmt != FORMAT:
            raise FamiliarityError(f"{p}: format {fmt}, this firmware reads {FORMAT}")
        if vectors.ndim != 2 or not len(vectors) == len(counts) == len(seen):
            raise FamiliarityError(f"{p}: vectors/counts/seen lengths disagree")
        if model_id is not None and saved_model and saved_model != model_id:
            raise FamiliarityError(f"{p}: made with model {saved_model}, running {model_id}")
        memory = cls(vectors.shape[1], settings)
        keep = min(len(vectors), memory.settings.capacity)
        order = np.argsort(seen)[-keep:]  # keep the most recently seen if capacity shrank
        memory._vectors[:keep] = vectors[order]
        norms = np.maximum(np.linalg.norm(vectors[order], axis=1, keepdims=True), 1e-12)
        memory._units[:keep] = vectors[order] / norms
        memory._counts[:keep] = counts[order]
        memory._seen[:keep] = seen[order]
        memory._born[:keep] = -np.inf  # a loaded place was explored before: settled at once
        memory.size = keep
        return memory

    def summary(self, now: float) -> str:
        strength = self.strengths(now)
        mean = float(strength.mean()) if self.size else math.nan
        return (
            f"{self.size}/{self.settings.capacity} places, mean strength {mean:.2f}, "
            f"{self.evicted} evicted, {self.forgotten} forgotten"
        )
