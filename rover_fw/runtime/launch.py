"""Launching a mission: pick the perception source, run the firmware, write the report.

Shared by ``rover-fw run`` (hardware) and ``rover-fw sim`` (the same firmware against
the simulated devices), so both show the same progress and write the same report.
"""

from __future__ import annotations

import logging
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from rich.console import Console
from rich.live import Live
from rich.text import Text

from rover_fw.config.schema import RoverConfig
from rover_fw.perception.encoders.base import EncoderError
from rover_fw.runtime.contacts import ContactSource
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.firmware import Firmware, PerceptionSource
from rover_fw.runtime.lockstep import Stepper, run_lockstep
from rover_fw.runtime.recorder import mission_recorder
from rover_fw.runtime.report import MapLayer, MissionSummary

log = logging.getLogger(__name__)

OracleFactory = Callable[[DeviceSet], PerceptionSource]


class PerceptionUnavailableError(RuntimeError):
    """The requested perception source cannot be built here; the message says why."""


def build_clip(config: RoverConfig, target: str) -> PerceptionSource:
    """CLIP perception as configured; when ONNX has no export, fall back to the torch hub cache."""
    from rover_fw.runtime.clip_source import PerceptionFrontend  # noqa: PLC0415 - torch/ORT

    try:
        return PerceptionFrontend.from_config(config, target)
    except EncoderError as first:
        pipe = config.pipeline
        if pipe.encoder != "onnx" or pipe.weights is not None:
            raise
        torch_pipe = pipe.model_copy(update={"encoder": "torch"})
        try:
            return PerceptionFrontend.from_config(
                config.model_copy(update={"pipeline": torch_pipe}), target
            )
        except EncoderError as second:
            raise EncoderError(f"{first}; and with torch: {second}") from None


@dataclass
class PerceptionChoice:
    """The outcome of trying CLIP: a source, or why there is none (then the oracle may do)."""

    source: PerceptionSource | None
    reason: str | None = None


def try_clip(config: RoverConfig, target: str) -> PerceptionChoice:
    """CLIP if ``pipeline.perception`` allows it and weights exist; never raises for those.

    Call it before any simulator renders: loading torch (triton) while the EGL
    renderer draws on another thread crashes the process (seen here, Mesa llvmpipe).
    """
    if config.pipeline.perception == "oracle":
        return PerceptionChoice(None, "pipeline.perception is oracle")
    try:
        return PerceptionChoice(build_clip(config, target))
    except EncoderError as exc:
        if config.pipeline.perception == "clip":
            raise PerceptionUnavailableError(f"CLIP perception unavailable: {exc}") from None
        return PerceptionChoice(None, str(exc))


def choose_perception(
    choice: PerceptionChoice, devices: DeviceSet, oracle: OracleFactory | None
) -> tuple[PerceptionSource, str]:
    """The source and its label: CLIP when :func:`try_clip` found it, else the oracle.

    The oracle exists only in simulation; the fallback is logged and labelled.
    """
    if choice.source is not None:
        return choice.source, "clip"
    if oracle is None:
        raise PerceptionUnavailableError(
            f"no perception: {choice.reason} (the oracle exists only in rover-fw sim)"
        )
    log.warning("perception: CLIP not used (%s); using the ORACLE (simulation only)", choice.reason)
    return oracle(devices), "oracle"


@dataclass
class MissionResult:
    summary: MissionSummary
    report: Path
    recording: Path | None


class ProgressView:
    """One status line: rich Live on a terminal, a log line every few seconds otherwise."""

    def __init__(self, console: Console | None = None, every_s: float = 5.0) -> None:
        self.console = console or Console(stderr=True)
        self.every_s = every_s
        self._live: Live | None = None
        self._last = -math.inf

    def __enter__(self) -> ProgressView:
        if self.console.is_terminal:
            self._live = Live(Text(""), console=self.console, refresh_per_second=4)
            self._live.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        if self._live is not None:
            self._live.__exit__(None, None, None)

    def line(self, fw: Firmware) -> str:
        m, pose = fw.mission, fw.snapshot().pose
        dist = f"{pose.distance:6.2f} m" if pose is not None else "   n/a"
        delay = fw.meter.percentile(50)
        halt = f"  HOLD: {', '.join(fw.supervisor.reasons)}" if fw.supervisor.halted else ""
        return (
            f"t={m.mission_time():6.1f} s  state={m.state:<11} distance={dist}  "
            f"frames={fw.log.frames:5d}  delay p50="
            f"{'n/a' if math.isnan(delay) else f'{delay * 1000:.0f} ms'}  "
            f"[{fw.perception_label}]{halt}"
        )

    def __call__(self, fw: Firmware) -> None:
        text = self.line(fw)
        if self._live is not None:
            self._live.update(Text(text))
        elif time.monotonic() - self._last >= self.every_s:
            self._last = time.monotonic()
            print(text, file=sys.stderr, flush=True)


def run_mission(
    config: RoverConfig,
    devices: DeviceSet,
    *,
    target: str,
    out_dir: Path,
    timeout_s: float,
    perception: PerceptionChoice | None = None,
    oracle: OracleFactory | None = None,
    truth: Callable[[], tuple[float, float, float]] | None = None,
    contacts: ContactSource | None = None,
    layer: MapLayer | None = None,
    gcs: bool = True,
    annotate: Callable[[MissionSummary], None] | None = None,
    lockstep: Stepper | None = None,
) -> MissionResult:
    """Run one mission on opened ``devices`` until it ends or ``timeout_s`` (wall) pass.

    ``truth`` and ``contacts`` are the simulation's ground truth (pose, body contacts);
    ``annotate`` adds what only the caller knows (the simulation's ground truth) to
    the summary before the report is written. With ``lockstep`` (a simulated world to
    step) the firmware runs without its threads, in turn with the world
    (:mod:`rover_fw.runtime.lockstep`).
    """
    choice = perception if perception is not None else try_clip(config, target)
    source, label = choose_perception(choice, devices, oracle)
    out_dir.mkdir(parents=True, exist_ok=True)
    recorder = mission_recorder(
        config,
        devices.clock,
        target=target,
        folder=out_dir,
        metadata={"perception": label, "target": target},
        layer=layer,
    )
    fw = Firmware(
        config,
        devices,
        source,
        target=target,
        perception_label=label,
        recorder=recorder,
        gcs=gcs,
        truth=truth,
        contacts=contacts,
    )
    try:
        with ProgressView() as view:
            if lockstep is not None:
                ended = run_lockstep(fw, lockstep, timeout_s=timeout_s, progress=view)
            else:
                fw.start()
                ended = fw.wait(timeout_s, progress=view)
        if not ended:
            log.warning("mission did not end within %.0f s; stopping", timeout_s)
    finally:
        fw.stop()
        if recorder is not None:
            recorder.close()
    summary = fw.summary()
    from rover_fw.runtime.clip_source import PerceptionFrontend  # noqa: PLC0415 - as in build_clip

    if isinstance(source, PerceptionFrontend):  # which backend ran, and why (auto's choice)
        summary.extra["encoder"] = source.encoder.describe()
    if annotate is not None:
        annotate(summary)
    report = fw.write_report(out_dir, layer, summary)
    return MissionResult(summary, report, recorder.path if recorder is not None else None)
