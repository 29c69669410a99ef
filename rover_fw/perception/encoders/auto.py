"""``pipeline.encoder: auto`` / ``precision: auto``: the fastest variant that agrees, measured here.

Every candidate the weights and this machine allow (backend x precision x device) is
built, run on the 24 probe tiles and timed on one grid of tiles. Agreement is the
minimum cosine against torch fp32's embeddings of those tiles, stored by the export
(``probe.npz``); without them (an older export, or torch weights) the first candidate,
always an fp32 one, is the reference. The fastest candidate whose agreement reaches
``pipeline.min_agreement`` is used. Which one that is depends on the CPU (int8 is fast
and exact with VNNI/AMX, bf16 needs AMX or AVX512-BF16, AVX2's int8 sums saturate), so
the choice is measured, never assumed, and kept in ``pipeline.auto_cache`` under a key
of the model, the CPU, the thread setting and the runtime versions: a rover measures
once, and again when any of them changes.
"""

from __future__ import annotations

import gc
import hashlib
import importlib.metadata
import importlib.util
import json
import logging
import os
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import onnxruntime as ort

from hal.tiles import InputSpec
from rover_fw.perception.encoders.base import Encoder, EncoderError
from rover_fw.perception.encoders.cpu import cpu_info
from rover_fw.perception.encoders.exported import is_export
from rover_fw.perception.encoders.ort_backend import GPU_PROVIDERS
from rover_fw.perception.encoders.probe import (
    REFERENCE_FILE,
    load_reference,
    min_cosine,
    probe_batches,
)

if TYPE_CHECKING:
    from rover_fw.config.schema import Pipeline

log = logging.getLogger(__name__)

#: image-tower precisions each backend runs on each device, fastest-to-check order: fp32
#: (the reference precision) first, so it is the reference when no stored one exists
PRECISIONS: dict[tuple[str, str], tuple[str, ...]] = {
    ("onnx", "cpu"): ("fp32", "int8", "int8-static"),
    ("openvino", "cpu"): ("fp32", "bf16", "int8-static"),
    ("onnx", "cuda"): ("fp32", "fp16", "int8-static"),
    ("torch", "cpu"): ("fp32",),
    ("torch", "cuda"): ("fp32", "fp16"),
}
RUNTIMES = ("onnxruntime", "openvino", "torch")


@dataclass(frozen=True)
class Candidate:
    backend: str  # pipeline.encoder value: onnx, openvino, torch
    precision: str
    device: str  # cpu or cuda

    @property
    def label(self) -> str:
        return f"{self.backend} {self.precision} ({self.device})"


@dataclass
class Trial:
    """One candidate measured: agreement on the probe, median seconds per grid, or why not."""

    candidate: Candidate
    agreement: float | None = None
    seconds: float | None = None
    error: str | None = None

    def passed(self, min_agreement: float) -> bool:
        return self.error is None and self.agreement is not None and self.agreement >= min_agreement


@dataclass
class AutoChoice:
    chosen: Candidate
    trials: list[Trial]
    reference: str  # what agreement was measured against
    min_agreement: float
    cached: bool = False
    measured_at: str = field(
        default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds")
    )

    def trial(self) -> Trial:
        return next(t for t in self.trials if t.candidate == self.chosen)

    def summary(self) -> str:
        """One line for the log and the mission report."""
        best = self.trial()
        if best.agreement is None or best.seconds is None:
            return f"chosen by auto: {self.chosen.label}, the only candidate (not measured)"
        passed = sum(t.passed(self.min_agreement) for t in self.trials)
        return (
            f"chosen by auto: {self.chosen.label}, {best.seconds * 1e3:.0f} ms per grid, "
            f"cos {best.agreement:.5f} vs {self.reference}; fastest of {passed} agreeing of "
            f"{len(self.trials)} measured{' (cached)' if self.cached else ''}"
        )

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> AutoChoice:
        trials = [Trial(Candidate(**t.pop("candidate")), **t) for t in data.pop("trials")]
        chosen = Candidate(**data.pop("chosen"))
        data.pop("cached", None)
        return cls(chosen, trials, cached=True, **data)


def candidates(pipeline: Pipeline, gpu: frozenset[str], has_bf16: bool) -> list[Candidate]:
    """What ``pipeline`` allows here: its backend(s), precision(s) and device(s).

    ``gpu``: the backends that see a CUDA GPU here.
    """
    weights = Path(pipeline.weights).expanduser() if pipeline.weights else None
    if pipeline.encoder != "auto":
        backends = [pipeline.encoder]
    elif weights is not None and is_export(weights):
        backends = ["onnx"]
        if importlib.util.find_spec("openvino") is not None:
            backends.append("openvino")
    else:
        backends = ["torch"]
    devices = {"cpu": ["cpu"], "cuda": ["cuda"]}.get(pipeline.device, ["cpu", "cuda"])
    out = []
    for device in devices:
        for backend in backends:
            if device == "cuda" and backend not in gpu:
                continue
            for precision in PRECISIONS.get((backend, device), ()):
                if pipeline.precision not in ("auto", precision):
                    continue
                if precision == "bf16" and not has_bf16:
                    continue
                out.append(Candidate(backend, precision, device))
    return out


def grid_batch(probe: Sequence[np.ndarray], tiles: int) -> np.ndarray:
    """``tiles`` probe tiles (repeated if the grid is larger than the probe) to time one frame."""
    return np.ascontiguousarray(np.resize(np.concatenate(probe), (tiles, *probe[0].shape[1:])))


def measure(
    pool: Sequence[Candidate],
    build: Callable[[Candidate], Encoder],
    reference: np.ndarray | None,
    tiles: int,
    *,
    rounds: int = 5,
    clock: Callable[[], float] = time.perf_counter,
    probe_for: Callable[[InputSpec], list[np.ndarray]] = probe_batches,
) -> list[Trial]:
    """Each candidate's trial. Without a ``reference`` the first embeddings are it."""
    trials = []
    probes: dict[InputSpec, list[np.ndarray]] = {}
    for candidate in pool:
        trial = Trial(candidate)
        trials.append(trial)
        encoder: Encoder | None = None
        try:
            encoder = build(candidate)
            spec = encoder.input_spec
            probe = probes.setdefault(spec, probe_for(spec))
            got = np.concatenate([encoder.encode_images(b) for b in probe])  # also the warm-up
            if reference is None:
                reference = got
            trial.agreement = min_cosine(got, reference)
            batch = grid_batch(probe, tiles)
            times = []
            for _ in range(rounds):
                t0 = clock()
                encoder.encode_images(batch)
                times.append(clock() - t0)
            trial.seconds = statistics.median(times)
        except Exception as exc:  # a runtime's failure on this machine only rules it out
            trial.error = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        finally:
            del encoder  # free one candidate's graphs before the next is built
            gc.collect()
        log.info(
            "auto: %-28s %s",
            candidate.label,
            trial.error
            or f"cos {trial.agreement:.5f}, {trial.seconds * 1e3:.1f} ms per {tiles} tiles",
        )
    return trials


def pick(trials: Sequence[Trial], min_agreement: float) -> Candidate:
    """The fastest trial that agrees; ties go to the earlier candidate."""
    passed = [t for t in trials if t.passed(min_agreement)]
    errors = {t.error for t in trials}
    if not passed and len(errors) == 1 and None not in errors:  # one cause (weights): say it
        raise EncoderError(f"no encoder candidate could be built: {errors.pop()}")
    if not passed:
        lines = "; ".join(
            f"{t.candidate.label}: {t.error or f'cos {t.agreement:.5f}'}" for t in trials
        )
        raise EncoderError(
            f"no encoder candidate reaches agreement {min_agreement} here ({lines or 'none'})"
        )
    return min(passed, key=lambda t: t.seconds if t.seconds is not None else float("inf")).candidate


def fixed(pipeline: Pipeline, candidate: Candidate) -> Pipeline:
    """``pipeline`` naming one candidate's backend, precision and device."""
    return pipeline.model_copy(
        update={
            "encoder": candidate.backend,
            "precision": candidate.precision,
            "device": candidate.device,
        }
    )


def cache_key(pipeline: Pipeline, pool: Sequence[Candidate]) -> str:
    """Changes with anything that may change the measurement's outcome."""
    weights = Path(pipeline.weights).expanduser() if pipeline.weights else None
    if weights is not None and is_export(weights):
        meta = json.loads((weights / "rover-clip.json").read_text(encoding="utf-8"))
        model = f"{meta['model']}@{meta['weights_id']}"
    elif weights is not None and weights.is_file():
        stat = weights.stat()
        model = f"{pipeline.model}:{weights}:{stat.st_size}:{stat.st_mtime_ns}"
    else:
        model = f"{pipeline.model}/{pipeline.pretrained}"
    versions = {}
    for name in RUNTIMES:
        try:
            versions[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            versions[name] = None
    parts = {
        "model": model,
        "cpu": cpu_info().describe(),
        "threads": pipeline.encoder_threads,
        "tiles": pipeline.grid_rows * pipeline.grid_cols,
        "resize": pipeline.tile_resize,
        "min_agreement": pipeline.min_agreement,
        "runtimes": versions,
        "candidates": [c.label for c in pool],
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:32]


def _read_cache(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return data if isinstance(data, dict) else {}
    except (OSError, ValueError):
        return {}


def _write_cache(path: Path, key: str, choice: AutoChoice) -> None:
    data = _read_cache(path)
    data[key] = choice.to_json()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
    tmp.replace(path)  # atomic: a rover starting beside a bench never reads half a file


def gpu_backends(pipeline: Pipeline) -> frozenset[str]:
    """Backends that see a CUDA GPU (torch asked only when torch weights are configured)."""
    if pipeline.device == "cpu":
        return frozenset()
    found = set()
    if any(p in ort.get_available_providers() for p in GPU_PROVIDERS):
        found.add("onnx")
    weights = Path(pipeline.weights).expanduser() if pipeline.weights else None
    wants_torch = pipeline.encoder == "torch" or (
        pipeline.encoder == "auto" and not (weights is not None and is_export(weights))
    )
    if wants_torch and importlib.util.find_spec("torch") is not None:
        import torch  # noqa: PLC0415 - only for torch weights, which load torch anyway

        if torch.cuda.is_available():
            found.add("torch")
    return frozenset(found)


def pool_for(pipeline: Pipeline) -> list[Candidate]:
    """The candidates of ``pipeline`` on this machine."""
    features = cpu_info().features
    bf16 = "amx_bf16" in features or "avx512_bf16" in features
    return candidates(pipeline, gpu_backends(pipeline), bf16)


def save_choice(pipeline: Pipeline, choice: AutoChoice) -> None:
    """Keep a choice measured elsewhere (``rover-fw bench``) where ``choose`` will find it."""
    if pipeline.auto_cache:
        cache = Path(pipeline.auto_cache).expanduser()
        _write_cache(cache, cache_key(pipeline, pool_for(pipeline)), choice)


def choose(pipeline: Pipeline, build: Callable[[Pipeline], Encoder]) -> AutoChoice:
    """Measure (or recall from ``pipeline.auto_cache``) the choice for ``pipeline`` here."""
    pool = pool_for(pipeline)
    if not pool:
        raise EncoderError(
            f"no encoder candidate for encoder {pipeline.encoder}, precision {pipeline.precision},"
            f" device {pipeline.device} on this machine"
        )
    if len(pool) == 1:  # nothing to compare: no measuring, no cache
        return AutoChoice(pool[0], [Trial(pool[0])], "nothing", pipeline.min_agreement)
    cache = Path(pipeline.auto_cache).expanduser() if pipeline.auto_cache else None
    key = cache_key(pipeline, pool)
    if cache is not None and key in (known := _read_cache(cache)):
        try:
            choice = AutoChoice.from_json(dict(known[key]))
            log.info("auto: %s (measured %s)", choice.summary(), choice.measured_at)
            return choice
        except (KeyError, TypeError, ValueError):
            log.warning("auto: unreadable cache entry in %s; measuring again", cache)
    weights = Path(pipeline.weights).expanduser() if pipeline.weights else None
    stored = load_reference(weights / REFERENCE_FILE) if weights and is_export(weights) else None
    reference = "torch fp32 (export probe)" if stored is not None else pool[0].label
    trials = measure(
        pool,
        lambda c: build(fixed(pipeline, c)),
        stored,
        pipeline.grid_rows * pipeline.grid_cols,
    )
    choice = AutoChoice(
        pick(trials, pipeline.min_agreement), trials, reference, pipeline.min_agreement
    )
    log.info("auto: %s", choice.summary())
    if cache is not None:
        _write_cache(cache, key, choice)
    return choice
