"""``pipeline.mode: auto``: run the stages concurrently only where that can be faster.

Concurrency pays when a stage waits: the encoder on a GPU, or on fewer CPU threads than
the cores this process may use, leaves a core for the slicer, correlation and decision
of the next frame. An encoder that already keeps every core busy gains nothing from
overlap and loses to it: the other stages then take time slices from the encoder's
threads (measured on two cores with ONNX Runtime int8, docs/runtime.md: 9.83 decisions/s
concurrent against 10.68 sequential; inference 98.9 ms against 84.5 ms). Perception
without an encoder (the simulator's oracle) keeps the concurrent pipeline.
"""

from __future__ import annotations

import os
from typing import Any

from rover_fw.config.schema import Pipeline


def usable_cores() -> int:
    """CPUs this process may run on (its affinity mask, not the machine's count)."""
    return len(os.sched_getaffinity(0))


def choose_mode(pipeline: Pipeline, source: Any, cores: int | None = None) -> tuple[str, str]:
    """The mode the pipeline runs in and why; ``source`` is the perception source."""
    if pipeline.mode != "auto":
        return pipeline.mode, "configured"
    encoder = getattr(source, "encoder", None)
    if encoder is None:
        return "concurrent", "auto: no encoder (oracle perception)"
    runs_on = str(getattr(encoder, "runs_on", "CPU"))
    if not runs_on.upper().startswith("CPU"):
        return "concurrent", f"auto: the encoder runs on {runs_on}, the CPU is free for the rest"
    cores = usable_cores() if cores is None else cores
    threads = pipeline.encoder_threads or cores
    if threads < cores:
        return "concurrent", f"auto: the encoder uses {threads} of {cores} cores"
    return "sequential", f"auto: the encoder on CPU uses all {cores} cores; overlap only steals"
