"""VL-Explore as a trial: the whole firmware on a simulated mission from a source to a target.

The rover starts at the spec's source point, the teddy bear stands at its target point,
and :func:`rover_fw.eval.sim_mission.run_sim_mission` runs the unchanged firmware, so a
trial is the mission ``rover-fw sim`` runs. The two ablations of the paper's "Ablation
Study" are the config's ``ablation`` section. The mission's report folder is kept under
the sweep's folder and named in the result, so the tables can link it.

A mission succeeds when it ends ``done`` (the firmware's own success rule: target lock,
then the target close ahead) with the rover's centre within ``ARRIVAL_RADIUS_M`` of the
target point by the simulator's ground truth: the firmware's rule reads the LiDAR's
forward range, which a rack post between the rover and a bear seen through the rack
also satisfies (measured on the bundled warehouse, start -> east_aisle: ``done`` 1.97 m
from the bear). The rover stops about 1 m short of the bear, so its path
length is the ground-truth distance driven plus the straight leg on to the target point,
as the baselines count theirs (rover_fw/eval/baselines/common.py); the distance driven
alone is in ``extra["driven_m"]``.

Wire-level missions are not bit-reproducible: the seed fixes the world, the oracle's
error model, the device models and the start heading, but the drivers' threads race the
simulation loop in wall time (docs/sim.md, "Time"). Lockstep missions
(``sim.mode: lockstep``, ``rover-fw eval --lockstep``) are: the same spec gives the same
mission (docs/sim.md, "Lockstep").
"""

from __future__ import annotations

import math
import re
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rover_fw.config.schema import RoverConfig
from rover_fw.eval.trial import TrialResult, TrialSpec

#: method name -> the whole ``ablation`` section it runs with (paper: "Ablation Study"),
#: so a config's own ablation keys never leak into another variant
ABLATIONS: dict[str, dict[str, Any]] = {
    "vl_explore": {"look_around": True, "familiarity_fixed": None},
    "vl_explore_no_look_around": {"look_around": False, "familiarity_fixed": None},
    "vl_explore_familiarity_fixed": {"look_around": True, "familiarity_fixed": 0.5},
}
DEFAULT_TARGET = "a brown teddy bear"
#: success: the bear within 1 m of the rover's front (target_lock.success_range_m), i.e.
#: about 1 m + the robot's radius (0.22 m) + the bear's (0.2 m) between the centres
ARRIVAL_RADIUS_M = 1.5


@dataclass(frozen=True)
class FirmwareSettings:
    """What every VL-Explore trial of a sweep shares; picklable, so it travels to workers."""

    map_path: str
    out_dir: str  # the sweep's folder; mission reports go under its missions/
    config: RoverConfig = field(default_factory=RoverConfig)
    target_text: str = DEFAULT_TARGET
    perception: str = "auto"  # auto: CLIP where weights exist, else the (labelled) oracle
    timeout_s: float | None = None  # wall seconds per mission; None: limits.time_limit_s
    real_time_factor: float | None = None  # None: the config's sim.real_time_factor


def pair_slug(source: str, target: str) -> str:
    """``SOURCE-TARGET`` with anything but letters, digits, ``_.-`` replaced: a file name."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", f"{source}-{target}")


def report_dir(spec: TrialSpec) -> str:
    """The mission's folder relative to the sweep's folder (what the tables link)."""
    return f"missions/{spec.method}/{pair_slug(spec.source, spec.target)}/seed{spec.seed}"


def start_heading(spec: TrialSpec) -> float:
    """Start yaw (rad): the spec's ``heading_deg`` option, else drawn from the seed.

    The seed, not the method, decides it, so VL-Explore and its ablations start alike.
    """
    options = dict(spec.options)
    if "heading_deg" in options:
        return math.radians(float(options["heading_deg"]))
    return float(np.random.default_rng(spec.seed).uniform(-math.pi, math.pi))


def mission_config(spec: TrialSpec, settings: FirmwareSettings) -> RoverConfig:
    """The sweep's config with this trial's seed, ablation, target text and perception, and
    no live view."""
    data = settings.config.model_dump()
    sim = {"seed": spec.seed}
    if settings.real_time_factor is not None:
        sim["real_time_factor"] = settings.real_time_factor
    updates = {
        "sim": sim,
        "ablation": ABLATIONS[spec.method],
        "prompts": {"target_text": settings.target_text},
        "pipeline": {"perception": settings.perception},
        "live_view": {"enabled": False},  # missions run side by side: one port, no server
    }
    for section, values in updates.items():
        data[section] = {**data[section], **values}
    return RoverConfig.model_validate(data)


def wall_budget(config: RoverConfig) -> float:
    """Wall seconds a mission may take when the sweep sets none: its time limit in wire
    mode (which runs at about real time); unbounded in lockstep, whose outcome must not
    depend on how loaded the host is (the mission's own limits end it in simulated time)."""
    return math.inf if config.sim.mode == "lockstep" else config.limits.time_limit_s


def run_firmware_trial(spec: TrialSpec, settings: FirmwareSettings) -> TrialResult:
    """One VL-Explore mission; one that does not end ``done`` is a failure (length inf)."""
    if spec.method not in ABLATIONS:
        raise ValueError(f"{spec.method!r} is not a firmware method ({', '.join(ABLATIONS)})")
    from rover_fw.eval.sim_mission import run_sim_mission  # noqa: PLC0415 - the firmware and
    # the simulator load only in the workers that run a mission, not in every baseline worker

    config = mission_config(spec, settings)
    relative = report_dir(spec)
    folder = Path(settings.out_dir) / relative
    shutil.rmtree(folder, ignore_errors=True)  # a mission interrupted before its result
    yaw = start_heading(spec)
    began = time.monotonic()
    mission = run_sim_mission(
        config,
        settings.map_path,
        target=settings.target_text,
        out_dir=folder,
        timeout_s=settings.timeout_s or wall_budget(config),
        start=(*spec.source_xy, yaw),
        target_at=spec.target_xy,
    )
    s = mission.summary
    trajectory = [(x, y) for _, x, y, _ in s.trajectory]
    final = math.dist(trajectory[-1] if trajectory else spec.source_xy, spec.target_xy)
    arrived = s.success and final <= ARRIVAL_RADIUS_M
    if arrived:
        trajectory.append(spec.target_xy)
    reason = f"{s.outcome}: {s.reason}"
    if s.success and not arrived:
        reason = f"not arrived: {final:.2f} m from the target (> {ARRIVAL_RADIUS_M} m); {reason}"
    return TrialResult(
        spec=spec,
        success=arrived,
        path_length_m=s.path_length_m + final if arrived else math.inf,
        reason=reason,
        duration_s=time.monotonic() - began,
        trajectory=trajectory,
        extra={
            "report_dir": relative,
            "perception": s.perception_source,
            "simulation": config.sim.mode,
            "outcome": s.outcome,
            "mission_time_s": s.duration_s,
            "driven_m": s.path_length_m,
            "final_distance_m": final,
            "contacts": s.contacts,
            "contact_episodes": len(s.contact_episodes),
            "revisits": s.revisit_share,
            "proximity_halts": s.proximity_halts,
            "halts_per_10m": s.halts_per_10m,
            "supervisor_trips": len(s.supervisor_events),
            "halts": sum(1 for _, _, to, _ in s.transitions if to == "halted"),
            "start_heading_deg": math.degrees(yaw),
            "ablation": ABLATIONS[spec.method],
            "recording": mission.recording.name if mission.recording is not None else None,
        },
    )
