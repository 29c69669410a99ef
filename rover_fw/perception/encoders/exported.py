"""What every runtime of ``rover-fw model export``'s towers shares (ONNX Runtime, OpenVINO).

The export directory, its metadata and tokenizer, the file of each tower variant and
the errors naming them are the same whichever runtime executes the graphs; a backend
only says how one tower file becomes a callable (:meth:`ExportedEncoder._compile`).
Imports neither torch nor a runtime.
"""

from __future__ import annotations

import json
import logging
from abc import abstractmethod
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from hal.tiles import InputSpec, ResizeMode
from rover_fw.perception.encoders.base import (
    Encoder,
    EncoderError,
    ModelInfo,
    WeightsError,
    unit_rows,
)
from rover_fw.perception.encoders.probe import REFERENCE_FILE, load_reference
from rover_fw.perception.encoders.tokenizer import ClipTokenizer

log = logging.getLogger(__name__)

METADATA = "rover-clip.json"  # written by rover_fw.perception.encoders.export
TEXT_PRECISIONS = ("fp32", "int8")

#: one tower graph as a function of its input (image batch or token ids)
Tower = Callable[[np.ndarray], np.ndarray]


def tower_file(tower: str, precision: str) -> str:
    return f"{tower}.onnx" if precision == "fp32" else f"{tower}.{precision}.onnx"


def is_export(path: Path) -> bool:
    """Whether ``path`` is an export directory (as opposed to a checkpoint file)."""
    return (path / METADATA).is_file()


def read_metadata(model_dir: Path, model: str | None) -> dict[str, Any]:
    """The export's metadata, checked against the configured model name."""
    expected = f"an export of {model}" if model else "an export"
    if not model_dir.is_dir():
        raise WeightsError(
            f"{model_dir}: no such ONNX model directory (expected {expected} by "
            "`rover-fw model export`)"
        )
    path = model_dir / METADATA
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(meta, dict):
            raise ValueError("not a JSON object")
        for key in ("model", "weights_id", "embed_dim", "context_length", "input"):
            if key not in meta:
                raise ValueError(f"missing key {key!r}")
    except FileNotFoundError:
        raise WeightsError(f"{path}: missing (is {model_dir} {expected}?)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise WeightsError(f"{path}: unreadable export metadata: {exc}") from None
    if model is not None and meta["model"] != model:
        raise WeightsError(f"{model_dir}: holds an export of {meta['model']}, expected {model}")
    return meta


def model_info(meta: dict[str, Any], resize_mode: ResizeMode | None) -> ModelInfo:
    spec = meta["input"]
    return ModelInfo(
        name=str(meta["model"]),
        weights_id=str(meta["weights_id"]),
        embed_dim=int(meta["embed_dim"]),
        input=InputSpec(
            size=(int(spec["size"][0]), int(spec["size"][1])),
            mean=tuple(float(v) for v in spec["mean"]),
            std=tuple(float(v) for v in spec["std"]),
            resize_mode=resize_mode or spec.get("resize_mode", "shortest"),
        ),
        context_length=int(meta["context_length"]),
    )


class ExportedEncoder(Encoder):
    """An export's image tower (built now) and text tower (built on the first cache miss)."""

    #: ``pipeline.encoder`` name of the runtime and the image-tower precisions it runs
    backend: ClassVar[str]
    precisions: ClassVar[tuple[str, ...]]
    #: precisions computed from another precision's graph (OpenVINO's bf16 runs the fp32 file)
    graph_of: ClassVar[dict[str, str]] = {}

    def __init__(
        self,
        model_dir: str | Path,
        *,
        model: str | None = None,
        precision: str = "fp32",
        device: str = "auto",
        resize_mode: ResizeMode | None = None,
        threads: int | None = None,
        text_precision: str = "fp32",
    ) -> None:
        if precision not in self.precisions:
            raise EncoderError(
                f"{self.backend} precision must be one of {', '.join(self.precisions)}, "
                f"got {precision!r}"
            )
        if text_precision not in TEXT_PRECISIONS:
            raise EncoderError(f"text precision must be fp32 or int8, got {text_precision!r}")
        self.model_dir = Path(model_dir).expanduser()
        self.info = model_info(read_metadata(self.model_dir, model), resize_mode)
        self.precision = precision
        # Text is encoded once per prompt and cached, so its tower stays fp32 by default
        # even when the image tower, which runs every frame, is not.
        self.text_precision = text_precision
        self.threads = threads
        self._setup(device)
        self._visual = self._load("visual", precision)
        self._text: Tower | None = None
        self._tokenizer: ClipTokenizer | None = None
        log.info("%s %s (%s) on %s", self.backend, self.model_id, precision, self.runs_on)

    @abstractmethod
    def _setup(self, device: str) -> None:
        """Pick the runtime's device; refuse what it cannot run (before any tower loads)."""

    @abstractmethod
    def _compile(self, path: Path, tower: str, precision: str) -> Tower:
        """The runtime's executable of one tower file (may raise anything on a bad file)."""

    def _load(self, tower: str, precision: str) -> Tower:
        path = self.model_dir / tower_file(tower, self.graph_of.get(precision, precision))
        expected = f"the {tower} tower of {self.info.name} ({precision})"
        if not path.is_file():
            hint = " (re-export with rover-fw model export)" if precision != "fp32" else ""
            raise WeightsError(f"{path}: missing, expected {expected}{hint}")
        try:
            return self._compile(path, tower, precision)
        except EncoderError:
            raise
        except Exception as exc:  # runtimes raise their own binding exception types
            detail = " ".join(str(exc).split())[:300]
            raise WeightsError(
                f"{path}: not a usable ONNX model for {expected}: {detail}"
            ) from None

    def reference(self) -> np.ndarray | None:
        """torch fp32's embeddings of the probe tiles, stored by the export (None: older export)."""
        return load_reference(self.model_dir / REFERENCE_FILE)

    def encode_images(self, batch: np.ndarray) -> np.ndarray:
        return unit_rows(self._visual(self.check_batch(batch)))

    def encode_texts(self, texts: Sequence[str]) -> np.ndarray:
        if not texts:
            return np.zeros((0, self.embed_dim), dtype=np.float32)
        if self._text is None:
            tok_path = self.model_dir / "tokenizer.json"
            try:
                self._tokenizer = ClipTokenizer.from_file(tok_path, self.info.context_length)
            except Exception as exc:  # tokenizers raises plain Exception for bad files
                raise WeightsError(
                    f"{tok_path}: unusable tokenizer for {self.info.name}: {exc}"
                ) from None
            self._text = self._load("text", self.text_precision)
        assert self._tokenizer is not None
        return unit_rows(self._text(self._tokenizer(list(texts))))
