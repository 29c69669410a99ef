"""The paper's performance table (Table "perf"), measured on this machine by ``rover-fw bench``.

One row = one pipeline mode (sequential, concurrent) x one encoder: a synthetic
30 fps camera of 640x480 frames, the four stages of :class:`Pipeline` (slicer,
encoder, middlewares, a real :class:`Mission` deciding) and, beside them, a control
loop at ``pipeline.control_rate_hz`` stepping the same mission as the firmware's does.
Per row: mean time in each stage, the decision delay (capture stamp -> decision),
throughput (decisions per second over windows of :data:`WINDOW` decisions, mean and
std, as the paper gives FPS), the control loop's achieved rate, and ratios against
the sequential torch row. Measured, never asserted: tests check the arithmetic only.
"""

from __future__ import annotations

import json
import math
import os
import platform
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from importlib import metadata
from typing import Any

import cv2
import numpy as np

from drivers.clock import SystemClock
from hal.types import Frame
from rover_fw.config.schema import RoverConfig
from rover_fw.perception.encoders.cpu import cpu_info
from rover_fw.perception.encoders.probe import camera_frame
from rover_fw.runtime.clip_source import PerceptionFrontend
from rover_fw.runtime.mailbox import Closed, LatestSlot
from rover_fw.runtime.pipeline import STAGE_NAMES, Packet, Pipeline, Stage
from statemachine import Mission

WINDOW = 5  # decisions per throughput sample
WARMUP = 2  # decisions not counted (first-run allocations, caches)
CAMERA_SEEDS = (20, 21, 22, 23)  # frames the synthetic camera cycles through
MODES = ("sequential", "concurrent")


class SyntheticCamera:
    """A camera thread writing the newest frame, read like a real one (newest unseen)."""

    def __init__(self, fps: float = 30.0) -> None:
        self.period = 1.0 / fps
        self._images = [camera_frame(seed) for seed in CAMERA_SEEDS]
        self._slot: LatestSlot[Frame] = LatestSlot()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="synthetic-camera", daemon=True)

    def _run(self) -> None:
        seq = 0
        next_at = time.monotonic()
        while not self._stop.is_set():
            self._slot.put(Frame(self._images[seq % len(self._images)], time.monotonic(), seq=seq))
            seq += 1
            next_at += self.period
            time.sleep(max(0.0, next_at - time.monotonic()))

    def read(self, timeout: float) -> Frame | None:
        try:
            return self._slot.get(timeout)
        except Closed:
            return None

    def __enter__(self) -> SyntheticCamera:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._slot.close()
        self._thread.join(1.0)


class ControlLoop:
    """The firmware's control loop in miniature: ``tick`` at ``rate_hz``, tick times kept."""

    def __init__(self, tick: Callable[[], Any], rate_hz: float) -> None:
        self._tick = tick
        self.period = 1.0 / rate_hz
        self.stamps: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="control", daemon=True)

    def _run(self) -> None:
        while not self._stop.is_set():
            t0 = time.monotonic()
            self.stamps.append(t0)
            self._tick()
            time.sleep(max(0.0, self.period - (time.monotonic() - t0)))

    def __enter__(self) -> ControlLoop:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join(1.0)


@dataclass
class Run:
    """One pipeline run past its warm-up: the decisions, when they came out, control ticks."""

    packets: list[Packet]
    done_at: list[float]
    ticks: list[float]


@dataclass
class Row:
    """One measured configuration; times in milliseconds, rates per second."""

    mode: str
    encoder: str  # candidate label, e.g. "onnx int8-static (cpu)"
    agreement: float | None  # min cosine on the probe tiles against torch fp32
    decisions: int
    stage_ms: dict[str, float]  # mean per stage
    delay_ms: float  # mean decision delay, capture -> decision
    delay_p50_ms: float
    delay_p95_ms: float
    throughput: float  # mean decisions/s over windows
    throughput_std: float
    period_ms: float  # mean time per decision (the windows' time over their decisions)
    control_hz: float
    control_p99_ms: float
    describe: str = ""

    @property
    def inference_ms(self) -> float:
        return self.stage_ms["inference"]

    @property
    def period_overhead(self) -> float:
        """Time per decision beyond the inference stage alone, as a fraction of it."""
        return self.period_ms / self.inference_ms - 1.0

    @property
    def delay_overhead(self) -> float:
        """Median decision delay beyond the inference stage alone, as a fraction of it."""
        return self.delay_p50_ms / self.inference_ms - 1.0


def summarise(runs: Sequence[Run]) -> dict[str, Any]:
    """Stage means, delays, throughput over windows (each inside one run) and control rate."""
    packets = [p for r in runs for p in r.packets]
    delays = 1e3 * np.array(
        [t - p.stamp for r in runs for p, t in zip(r.packets, r.done_at, strict=True)]
    )
    spans = [
        r.done_at[i + WINDOW] - r.done_at[i]
        for r in runs
        for i in range(0, len(r.done_at) - WINDOW, WINDOW)
    ]
    rates = [WINDOW / span for span in spans]
    if not rates:
        raise ValueError(f"need runs of at least {WINDOW + 1} decisions past the warm-up")
    gaps = np.concatenate([np.diff(r.ticks) for r in runs])
    return {
        "decisions": len(packets),
        "stage_ms": {
            name: float(np.mean([p.stage_seconds[name] for p in packets]) * 1e3)
            for name in STAGE_NAMES
        },
        "delay_ms": float(delays.mean()),
        "delay_p50_ms": float(np.percentile(delays, 50)),
        "delay_p95_ms": float(np.percentile(delays, 95)),
        "throughput": float(np.mean(rates)),
        "throughput_std": float(np.std(rates)),
        "period_ms": float(np.mean(spans) / WINDOW * 1e3),
        "control_hz": float(len(gaps) / gaps.sum()) if len(gaps) else math.nan,
        "control_p99_ms": float(np.percentile(gaps, 99) * 1e3) if len(gaps) else math.nan,
    }


def collect(config: RoverConfig, front: PerceptionFrontend, mode: str, decisions: int) -> Run:
    """Run the pipeline in ``mode`` until ``decisions`` decisions past the warm-up came out."""
    mission = Mission(config)
    mission.start(now=time.monotonic())
    lock = threading.Lock()
    packets: list[Packet] = []
    done_at: list[float] = []
    enough = threading.Event()

    def decide(perception: Any) -> Any:
        with lock:
            return mission.step(perception, None, None, halted=False, now=time.monotonic())

    def control_tick() -> None:
        with lock:
            mission.step(None, None, None, halted=False, now=time.monotonic())

    def sink(_command: Any, packet: Packet) -> None:
        done_at.append(time.monotonic())
        packets.append(packet)
        if len(packets) >= decisions + WARMUP:
            enough.set()

    front.reset_mission()
    with SyntheticCamera() as camera:
        pipe = Pipeline(
            camera.read,
            [
                Stage("preprocess", front.preprocess),
                Stage("inference", front.infer),
                Stage("correlation", front.correlate),
                Stage("decision", decide),
            ],
            sink,
            SystemClock(),
            mode=mode,  # type: ignore[arg-type]
        )
        with ControlLoop(control_tick, config.pipeline.control_rate_hz) as control, pipe:
            if not enough.wait(60.0 + decisions * 10.0):
                raise RuntimeError(f"{mode}: only {len(packets)} decisions came out")
    first = done_at[WARMUP - 1]  # control ticks of the measured span only
    return Run(packets[WARMUP:], done_at[WARMUP:], [t for t in control.stamps if t >= first])


def run_rows(
    config: RoverConfig,
    front: PerceptionFrontend,
    *,
    label: str,
    agreement: float | None,
    decisions: int,
    repeat: int = 1,
) -> list[Row]:
    """One row per mode; with ``repeat`` the modes alternate in that many shorter runs, so
    that other work on the machine weighs on both alike."""
    per_run = max(WINDOW + 1, math.ceil(decisions / repeat))
    runs: dict[str, list[Run]] = {mode: [] for mode in MODES}
    for _ in range(repeat):
        for mode in MODES:
            runs[mode].append(collect(config, front, mode, per_run))
    return [
        Row(
            mode=mode,
            encoder=label,
            agreement=agreement,
            describe=front.encoder.describe(),
            **summarise(runs[mode]),
        )
        for mode in MODES
    ]


def _version(name: str) -> str:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return "not installed"


@dataclass
class Header:
    """Where and how the table was measured."""

    cpu: str
    machine: str
    python: str
    threads: dict[str, Any]
    load_average: tuple[float, float, float]
    runtimes: dict[str, str]
    command: str

    @classmethod
    def here(cls, config: RoverConfig, command: str) -> Header:
        pipe = config.pipeline
        threads: dict[str, Any] = {
            "pipeline.encoder_threads": pipe.encoder_threads or "library default (all cores)",
            "pipeline.slicer_threads (OpenCV)": pipe.slicer_threads or cv2.getNumThreads(),
            "ONNX Runtime inter-op": 1,
            "OpenVINO streams": 1,
        }
        for var in ("OMP_NUM_THREADS", "OMP_WAIT_POLICY", "OPENBLAS_NUM_THREADS"):
            threads[var] = os.environ.get(var, "unset")
        return cls(
            cpu=cpu_info().describe(),
            machine=f"{platform.system()} {platform.machine()}",
            python=platform.python_version(),
            threads=threads,
            load_average=os.getloadavg(),
            runtimes={n: _version(n) for n in ("onnxruntime", "openvino", "torch", "numpy")},
            command=command,
        )


@dataclass
class Table:
    header: Header
    rows: list[Row] = field(default_factory=list)
    auto: str | None = None  # what pipeline.encoder auto chose here, and why
    extra: dict[str, str] = field(default_factory=dict)  # control, sim and mission figures

    def baseline(self) -> Row | None:
        """The sequential torch fp32 row the ratios are taken against (else the first row)."""
        seq = [r for r in self.rows if r.mode == "sequential"]
        return next((r for r in seq if r.encoder.startswith("torch fp32")), seq[0] if seq else None)

    def markdown(self) -> str:
        h = self.header
        lines = [
            f"Command: `{h.command}`",
            "",
            f"CPU: {h.cpu} ({h.machine}, python {h.python})",
            "",
            "Threads: " + ", ".join(f"{k} = {v}" for k, v in h.threads.items()),
            "",
            "Runtimes: " + ", ".join(f"{k} {v}" for k, v in h.runtimes.items()),
            "",
            "Load average at start: " + " / ".join(f"{x:.2f}" for x in h.load_average),
            "",
            "| mode | encoder | agreement (min cos) | P (ms) | I (ms) | C (ms) | D (ms) "
            "| total delay mean (ms) | delay p50 (ms) | throughput (decisions/s) "
            "| x throughput | x delay | overhead over I | control loop (Hz) |",
            "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
        ]
        base = self.baseline()
        for r in self.rows:
            cos = f"{r.agreement:.5f}" if r.agreement is not None else "reference"
            s = r.stage_ms
            ratio_t = r.throughput / base.throughput if base else math.nan
            ratio_d = base.delay_ms / r.delay_ms if base else math.nan
            lines.append(
                f"| {r.mode} | {r.encoder} | {cos} | {s['preprocess']:.2f} | "
                f"{s['inference']:.1f} | {s['correlation']:.2f} | {s['decision']:.2f} | "
                f"{r.delay_ms:.1f} | {r.delay_p50_ms:.1f} | "
                f"{r.throughput:.2f} ± {r.throughput_std:.2f} | {ratio_t:.2f} | {ratio_d:.2f} | "
                f"{100 * r.period_overhead:+.0f}% | {r.control_hz:.1f} |"
            )
        lines += [
            "",
            "x throughput / x delay: against the sequential torch fp32 row (higher is better); "
            "overhead over I: time per decision beyond the inference stage's own time.",
        ]
        if self.auto:
            lines += ["", f"`pipeline.encoder: auto` here: {self.auto}"]
        if self.extra:
            lines += ["", "| measured | value |", "|---|---|"]
            lines += [f"| {k} | {v} |" for k, v in self.extra.items()]
        return "\n".join(lines) + "\n"

    def to_json(self) -> str:
        data = {
            "header": asdict(self.header),
            "rows": [
                {
                    **asdict(r),
                    "period_overhead": r.period_overhead,
                    "delay_overhead": r.delay_overhead,
                }
                for r in self.rows
            ],
            "baseline": asdict(b) if (b := self.baseline()) else None,
            "auto": self.auto,
            "extra": self.extra,
        }
        return json.dumps(data, indent=2) + "\n"
