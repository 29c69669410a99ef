"""The CLIP perception source: Frame -> Perception, in three stages the pipeline can split.

``preprocess`` (slicer, CPU), ``infer`` (encoder, the expensive one) and
``correlate`` (the three middlewares) are separate so the runtime can run them
as concurrent stages handing on only their newest result; ``__call__`` runs all
three in sequence.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from hal.perception import Embedded, Perception
from hal.tiles import Slicer, Tiles
from hal.types import Frame
from rover_fw.config.schema import RoverConfig
from rover_fw.middleware.contrast import ContrastMiddleware
from rover_fw.middleware.familiarity import FamiliarityMiddleware, FamiliaritySettings
from rover_fw.middleware.prompts import PromptDatabase, load_database, target_database
from rover_fw.perception.encoders import Encoder, build_encoder
from rover_fw.perception.text_cache import TextEmbeddingCache

log = logging.getLogger(__name__)

#: target grid when no target is set (pure exploration): no tile can claim the target
NO_TARGET = -1.0


@dataclass
class PerceptionFrontend:
    """Slicer + encoder + navigability/target/familiarity middlewares."""

    slicer: Slicer
    encoder: Encoder
    navigability: ContrastMiddleware
    familiarity: FamiliarityMiddleware | None = None
    target: ContrastMiddleware | None = None
    cache: TextEmbeddingCache | None = None
    temperature: float = 100.0
    bad_tiles: int = 0  # tiles whose embedding was not finite (scored as neutral)

    def __post_init__(self) -> None:
        if self.slicer.spec != self.encoder.input_spec:
            raise ValueError(
                f"slicer input {self.slicer.spec} differs from the encoder's "
                f"{self.encoder.input_spec}"
            )

    # --- the three pipeline stages ----------------------------------------------
    def preprocess(self, frame: Frame) -> Tiles:
        return self.slicer.slice(frame)

    def infer(self, tiles: Tiles) -> Embedded:
        embeddings = self.encoder.encode_images(tiles.batch)
        bad = ~np.isfinite(embeddings).all(axis=1)
        if bad.any():  # a numeric glitch must neither crash the loop nor poison the memory
            self.bad_tiles += int(bad.sum())
            log.warning("encoder returned non-finite embeddings for tiles %s", np.flatnonzero(bad))
            embeddings = np.where(bad[:, None], 0.0, embeddings).astype(np.float32)
        return Embedded(embeddings, tiles.std, tiles.rows, tiles.cols, tiles.stamp, tiles.seq)

    def correlate(self, embedded: Embedded) -> Perception:
        nav = self.navigability.score(embedded)
        if self.target is not None:
            target = self.target.score(embedded)
        else:
            target = np.full_like(nav, NO_TARGET)
        if self.familiarity is not None:
            familiarity = self.familiarity.score(embedded)
        else:
            familiarity = np.zeros_like(nav)
        return Perception(
            navigability=nav,
            target=target,
            familiarity=familiarity,
            std=embedded.grid(embedded.std),
            stamp=embedded.stamp,
            seq=embedded.seq,
            source="clip",
        )

    def __call__(self, frame: Frame) -> Perception:
        return self.correlate(self.infer(self.preprocess(frame)))

    # --- mission control ------------------------------------------------------------
    def set_target(self, database: PromptDatabase | None) -> None:
        """Use ``database`` as the target prompts (None: exploration without a target)."""
        if database is None:
            self.target = None
            return
        cache = self.cache or TextEmbeddingCache(None)
        self.target = ContrastMiddleware.build(database, self.encoder, cache, self.temperature)

    def reset_mission(self) -> None:
        """Forget the places of the previous mission."""
        if self.familiarity is not None:
            self.familiarity.reset()

    # --- construction -----------------------------------------------------------------
    @classmethod
    def from_config(
        cls,
        config: RoverConfig,
        target_text: str | None = None,
        encoder: Encoder | None = None,
    ) -> PerceptionFrontend:
        """Build everything from the rover config; ``target_text`` overrides prompts.target_text."""
        pipe, prompts = config.pipeline, config.prompts
        if pipe.slicer_threads is not None:
            # One thread: the six tile resizes are too small to split (3.9 ms on one thread,
            # 5.8 ms on two, best of 100 here) and a second thread takes the encoder's core.
            cv2.setNumThreads(pipe.slicer_threads)
        encoder = encoder or build_encoder(pipe)
        slicer = Slicer(pipe.grid_rows, pipe.grid_cols, pipe.overlap, encoder.input_spec)
        cache = TextEmbeddingCache(Path(prompts.cache_dir).expanduser())
        nav_db = load_database(prompts.navigability)
        navigability = ContrastMiddleware.build(nav_db, encoder, cache, prompts.temperature)
        familiarity = FamiliarityMiddleware(
            encoder.embed_dim, FamiliaritySettings.from_config(config.familiarity)
        )
        front = cls(slicer, encoder, navigability, familiarity, None, cache, prompts.temperature)
        text = target_text if target_text is not None else prompts.target_text
        if prompts.target is not None:
            front.set_target(load_database(prompts.target, target=text))
        elif text is not None:
            front.set_target(target_database(text))
        log.info(
            "perception: %s, %d navigability prompts, target %s, %d prompts encoded",
            encoder.describe(),
            len(nav_db.prompts),
            repr(text) if front.target else "none",
            cache.encoded,
        )
        return front
