"""One firmware mission in the simulated world: rig, devices, perception, run, report.

``rover-fw sim`` and the evaluation's VL-Explore trials both call :func:`run_sim_mission`,
so a trial in a sweep is exactly the mission a user runs by hand. It lives in
``rover_fw.eval`` because the runtime may not import the simulated rig (the layer
contracts in pyproject.toml); the CLI sits above both.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from rover_fw.config.schema import RoverConfig
from rover_fw.runtime.devices import DeviceSet
from rover_fw.runtime.launch import MissionResult, run_mission, try_clip
from rover_fw.runtime.oracle_source import OraclePerception
from rover_fw.runtime.report import MapLayer, MissionSummary
from sim_hal.direct.rig import LockstepRig
from sim_hal.oracle import Oracle
from sim_hal.rig import SimRig
from sim_hal.world.occupancy import MapError


class SimSetupError(RuntimeError):
    """The simulation cannot be built (bad map, unknown place, start inside a wall)."""


def oracle_camera(config: RoverConfig) -> RoverConfig:
    """``config`` with the sim camera at the oracle's render size and backend.

    The oracle's tile scores are pixel fractions and percentiles, the same at 160 x 120
    as at 640 x 480 within 0.01 (docs/sim.md), and a render is most of an oracle
    mission's wall time.
    """
    o = config.sim.oracle
    return config.model_copy(
        update={
            "camera": config.camera.model_copy(
                update={"width": o.render_width, "height": o.render_height}
            ),
            "sim": config.sim.model_copy(update={"render_backend": o.render_backend}),
        }
    )


def run_sim_mission(
    config: RoverConfig,
    map_path: str | Path,
    *,
    target: str,
    out_dir: Path,
    timeout_s: float,
    start: Sequence[float] | str | None = None,
    target_at: Sequence[float] | str | None = "target",
    gcs: bool = False,
) -> MissionResult:
    """Run the unchanged firmware against a :class:`SimRig` on ``map_path`` and write its report.

    ``sim.mode`` picks the wire-level rig (real drivers, threads) or the lockstep one.
    Perception follows ``pipeline.perception``: CLIP where weights exist, else the oracle
    (labelled, on :func:`oracle_camera`'s render). The summary gets the simulation's
    ground truth: contacts, the target's position and the final distance to it. Raises
    :class:`SimSetupError` when the rig cannot be built and
    ``PerceptionUnavailableError`` when CLIP is required but absent.
    """
    choice = try_clip(config, target)  # before the renderer starts (see try_clip)
    if choice.source is None:  # the oracle will perceive: it needs only a small render
        config = oracle_camera(config)
    lockstep = config.sim.mode == "lockstep"
    try:
        rig: SimRig | LockstepRig = (LockstepRig if lockstep else SimRig)(
            config, map_path, start=start, target_at=target_at
        )
    except (MapError, KeyError, ValueError, OSError) as exc:
        raise SimSetupError(f"cannot build the simulation: {exc}") from exc
    try:
        fw_config = config.with_devices(rig.device_strings())
        rig.start()
        devices = DeviceSet.from_config(fw_config, **rig.device_context())
        target_place = rig.world.target
        grid = rig.world.occupancy
        oracles: list[Oracle] = []  # the mission's oracle, if it runs one, for its truth

        def oracle_source(d: DeviceSet) -> OraclePerception:
            oracles.append(Oracle(d.camera, fw_config))
            return OraclePerception(
                oracles[-1], fw_config.sim.oracle.descriptor_dim, fw_config.familiarity
            )

        def annotate(summary: MissionSummary) -> None:
            if target_place is not None:
                summary.target_xy = (target_place.x, target_place.y)
                summary.extra["final distance to target (truth)"] = (
                    f"{rig.world.target_range():.2f} m"
                )
            summary.extra["map"] = str(map_path)
            summary.extra["simulation"] = (
                "lockstep (in-process devices, one thread)"
                if lockstep
                else "wire-level (real drivers, threads)"
            )
            summary.extra["render backend"] = rig.world.backend
            for oracle in oracles:  # familiarity against the seen views (docs/sim.md)
                truth = oracle.familiarity_truth()
                summary.extra["familiarity AUC (truth)"] = round(truth.auc, 3)
                summary.extra["familiarity scores (truth)"] = truth.describe()

        try:
            return run_mission(
                fw_config,
                devices,
                target=target,
                out_dir=out_dir,
                timeout_s=timeout_s,
                perception=choice,
                oracle=oracle_source,
                truth=rig.truth,
                contacts=rig.world,
                layer=MapLayer(
                    grid.blocked(config.sim.unknown_cells),
                    grid.resolution,
                    (grid.origin[0], grid.origin[1]),
                    None if target_place is None else (target_place.x, target_place.y),
                ),
                gcs=gcs,
                annotate=annotate,
                lockstep=rig if isinstance(rig, LockstepRig) else None,
            )
        finally:
            devices.close()
    finally:
        rig.close()
