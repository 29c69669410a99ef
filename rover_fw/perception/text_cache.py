"""On-disk cache of prompt embeddings keyed by model, weights and prompt text.

Encoding a prompt database takes seconds to tens of seconds on the rover's CPU;
its embeddings only change with the model, its weights or the text. One ``.npz``
per encoder :attr:`~rover_fw.perception.encoders.Encoder.cache_id` holds the texts
and their vectors; a warm start with the same prompts encodes nothing. Files are
replaced atomically; an unreadable one is logged, counted and rebuilt, never fatal.
"""

from __future__ import annotations

import hashlib
import logging
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from rover_fw.perception.encoders.base import Encoder

log = logging.getLogger(__name__)


class TextEmbeddingCache:
    """Prompt -> unit vector, persisted under ``directory`` (memory only when None)."""

    def __init__(self, directory: str | Path | None) -> None:
        self.directory = Path(directory).expanduser() if directory is not None else None
        self._memory: dict[str, dict[str, np.ndarray]] = {}
        self.encoded = 0  # prompts actually sent to an encoder (tests and logs)
        self.corrupt_files = 0

    def path_for(self, cache_id: str) -> Path | None:
        if self.directory is None:
            return None
        digest = hashlib.sha256(cache_id.encode("utf-8")).hexdigest()[:24]
        return self.directory / f"{digest}.npz"

    def _load(self, cache_id: str) -> dict[str, np.ndarray]:
        if cache_id in self._memory:
            return self._memory[cache_id]
        table: dict[str, np.ndarray] = {}
        path = self.path_for(cache_id)
        if path is not None and path.is_file():
            try:
                with np.load(path, allow_pickle=False) as data:
                    if str(data["cache_id"]) != cache_id:
                        raise ValueError(f"holds {data['cache_id']!s}, not {cache_id}")
                    texts, vectors = data["texts"], data["vectors"]
                    if vectors.ndim != 2 or len(texts) != len(vectors):
                        raise ValueError(f"texts {texts.shape} / vectors {vectors.shape} disagree")
                    table = {
                        str(t): v.astype(np.float32) for t, v in zip(texts, vectors, strict=True)
                    }
            except Exception as exc:  # a truncated/garbled npz raises zipfile/OSError/ValueError
                self.corrupt_files += 1
                log.warning("text-embedding cache %s unusable (%s): rebuilding it", path, exc)
                table = {}
        self._memory[cache_id] = table
        return table

    def _save(self, cache_id: str, table: dict[str, np.ndarray]) -> None:
        path = self.path_for(cache_id)
        if path is None or not table:
            return
        path.parent.mkdir(parents=True, exist_ok=True)
        texts = np.array(list(table), dtype=np.str_)
        vectors = np.stack(list(table.values())).astype(np.float32)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".npz")
        try:
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, cache_id=np.array(cache_id), texts=texts, vectors=vectors)
            os.replace(tmp, path)
        except OSError as exc:
            log.warning("cannot write text-embedding cache %s: %s", path, exc)
            Path(tmp).unlink(missing_ok=True)

    def embed(self, encoder: Encoder, texts: Sequence[str]) -> np.ndarray:
        """M x D embeddings of ``texts``; only prompts not cached yet are encoded (once)."""
        cache_id = encoder.cache_id
        table = self._load(cache_id)
        missing = list(dict.fromkeys(t for t in texts if t not in table))
        if missing:
            vectors = encoder.encode_texts(missing)
            if vectors.shape != (len(missing), encoder.embed_dim):
                raise ValueError(
                    f"encoder returned {vectors.shape} for {len(missing)} prompts, "
                    f"expected ({len(missing)}, {encoder.embed_dim})"
                )
            table.update(zip(missing, vectors.astype(np.float32), strict=True))
            self.encoded += len(missing)
            self._save(cache_id, table)
        if not texts:
            return np.zeros((0, encoder.embed_dim), dtype=np.float32)
        return np.stack([table[t] for t in texts])
