"""CLIP's byte-level BPE tokenizer without torch, for the ONNX Runtime backend.

open_clip's own tokenizer imports torch, so ``rover-fw model export`` writes the
vocabulary and merges of the model's tokenizer as a Hugging Face ``tokenizers``
file, and the ONNX rover tokenises with that (Rust, no torch). The text cleaning
mirrors open_clip's ``clean='lower'`` (ftfy, HTML unescape, whitespace, lower
case); tests check the token ids equal open_clip's.
"""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import ftfy
import numpy as np
from tokenizers import Regex, Tokenizer, models, pre_tokenizers

SOT = "<start_of_text>"
EOT = "<end_of_text>"
#: open_clip SimpleTokenizer's split pattern (the special tokens are matched separately)
SPLIT_PATTERN = r"""'s|'t|'re|'ve|'m|'ll|'d|[\p{L}]+|[\p{N}]|[^\s\p{L}\p{N}]+"""


def clean_text(text: str) -> str:
    """open_clip's ``clean='lower'``: ftfy, HTML unescape twice, one spacing, lower case."""
    text = html.unescape(html.unescape(ftfy.fix_text(text))).strip()
    return " ".join(text.split()).lower()


def build_tokenizer(encoder: dict[str, int], merges: Sequence[tuple[str, str]]) -> Tokenizer:
    """A ``tokenizers`` BPE equal to open_clip's SimpleTokenizer with this vocabulary."""
    bpe = models.BPE(
        vocab=dict(encoder),
        merges=[tuple(m) for m in merges],
        end_of_word_suffix="</w>",
        fuse_unk=False,
    )
    tok = Tokenizer(bpe)
    tok.pre_tokenizer = pre_tokenizers.Sequence(
        [
            pre_tokenizers.Split(Regex(SPLIT_PATTERN), behavior="removed", invert=True),
            pre_tokenizers.ByteLevel(add_prefix_space=False, use_regex=False),
        ]
    )
    tok.add_special_tokens([SOT, EOT])
    return tok


def tokenizer_from_open_clip(simple: Any) -> Tokenizer:
    """Convert an ``open_clip.tokenizer.SimpleTokenizer`` (export time only).

    Other tokenizers (Hugging Face ones of SigLIP-style models) or other cleaning
    modes would not be reproduced exactly, so they are refused.
    """
    kind = type(simple).__name__
    clean = getattr(getattr(simple, "clean_fn", None), "__name__", "")
    if kind != "SimpleTokenizer" or clean != "_clean_lower" or simple.reduction_fn is not None:
        raise ValueError(
            f"only open_clip's CLIP BPE tokenizer with clean='lower' can be exported for the "
            f"torch-free runtime (this model uses {kind}, clean {clean or 'unknown'})"
        )
    merges = sorted(simple.bpe_ranks, key=simple.bpe_ranks.get)
    return build_tokenizer(simple.encoder, merges)


class ClipTokenizer:
    """Texts -> M x context_length int64 ids: SOT, BPE ids, EOT, zero padding."""

    def __init__(self, tokenizer: Tokenizer, context_length: int = 77) -> None:
        self._tok = tokenizer
        self.context_length = context_length
        sot, eot = tokenizer.token_to_id(SOT), tokenizer.token_to_id(EOT)
        if sot is None or eot is None:
            raise ValueError(f"tokenizer lacks {SOT} / {EOT}")
        self.sot, self.eot = sot, eot

    @classmethod
    def from_file(cls, path: Path, context_length: int = 77) -> ClipTokenizer:
        return cls(Tokenizer.from_file(str(path)), context_length)

    def __call__(self, texts: Sequence[str]) -> np.ndarray:
        out = np.zeros((len(texts), self.context_length), dtype=np.int64)
        encoded = self._tok.encode_batch([clean_text(t) for t in texts], add_special_tokens=False)
        for row, enc in enumerate(encoded):
            ids = [*[self.sot, *enc.ids][: self.context_length - 1], self.eot]
            out[row, : len(ids)] = ids
        return out
