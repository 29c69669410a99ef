"""Vision-language correlation by positive/negative contrast (navigability and target).

For tile i with unit embedding e_i and prompt embeddings t_j (cosine s_ij = e_i . t_j):

    L+_i = log( mean_{j in P} exp(tau * s_ij) )        (soft maximum over the positive set)
    L-_i = log( mean_{j in N} exp(tau * s_ij) )
    score_i = tanh((L+_i - L-_i) / 2) = (M+ - M-) / (M+ + M-),   M = mean exp(tau s)

so the score lies in (-1, 1), is positive exactly when the positive set wins, is
unchanged when every similarity of a tile shifts by the same amount (the drift
with lighting the paper's contrast is there to cancel), does not depend on how
many prompts each set has, and tends to the sign of "best positive minus best
negative" as tau grows. tau defaults to CLIP's trained logit scale, 100.
"""

from __future__ import annotations

import numpy as np
from scipy.special import logsumexp

from hal.perception import Embedded
from rover_fw.middleware.base import Middleware, cosines
from rover_fw.middleware.prompts import PromptDatabase
from rover_fw.perception.encoders.base import Encoder
from rover_fw.perception.text_cache import TextEmbeddingCache

DEFAULT_TEMPERATURE = 100.0


def contrast_scores(
    sim_positive: np.ndarray, sim_negative: np.ndarray, temperature: float = DEFAULT_TEMPERATURE
) -> np.ndarray:
    """Per-row contrast score from N x P and N x M similarity matrices (formula above)."""
    if sim_positive.shape[1] == 0 or sim_negative.shape[1] == 0:
        raise ValueError("both prompt sets need at least one prompt")
    pos = np.asarray(sim_positive, dtype=np.float64) * temperature
    neg = np.asarray(sim_negative, dtype=np.float64) * temperature
    lp = logsumexp(pos, axis=1) - np.log(pos.shape[1])
    ln = logsumexp(neg, axis=1) - np.log(neg.shape[1])
    return np.tanh((lp - ln) / 2.0).astype(np.float32)


class ContrastMiddleware(Middleware):
    """Scores tiles against one prompt database's positive and negative sets."""

    def __init__(
        self,
        database: PromptDatabase,
        positive: np.ndarray,
        negative: np.ndarray,
        temperature: float = DEFAULT_TEMPERATURE,
    ) -> None:
        if positive.shape[0] != len(database.positive) or negative.shape[0] != len(
            database.negative
        ):
            raise ValueError(
                f"{database.name}: {positive.shape[0]}/{negative.shape[0]} embeddings for "
                f"{len(database.positive)}/{len(database.negative)} prompts"
            )
        self.database = database
        self.positive = np.ascontiguousarray(positive, dtype=np.float32)
        self.negative = np.ascontiguousarray(negative, dtype=np.float32)
        self.temperature = temperature

    @classmethod
    def build(
        cls,
        database: PromptDatabase,
        encoder: Encoder,
        cache: TextEmbeddingCache,
        temperature: float = DEFAULT_TEMPERATURE,
    ) -> ContrastMiddleware:
        """Embed the database's prompts through the cache (a warm start encodes nothing)."""
        vectors = cache.embed(encoder, database.prompts)
        n = len(database.positive)
        return cls(database, vectors[:n], vectors[n:], temperature)

    def similarities(self, embeddings: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """N x P and N x M cosine similarities (all vectors are unit length)."""
        return cosines(embeddings, self.positive), cosines(embeddings, self.negative)

    def score(self, frame: Embedded) -> np.ndarray:
        pos, neg = self.similarities(frame.embeddings)
        return frame.grid(contrast_scores(pos, neg, self.temperature))
