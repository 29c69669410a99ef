"""Settings of the simulated world and of the oracle perception (docs/sim.md)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from hal.settings import DeviceSettings, GridSettings, NonNegative, Positive, Section, Share


class OracleSettings(Section):
    """Simulation-only perception from the renderer's segmentation and depth (docs/sim.md)."""

    blocked_distance_m: Positive = 0.6
    open_distance_m: Positive = 3.0
    obstacle_percentile: Annotated[float, Field(ge=0, le=100)] = 10.0
    min_obstacle_fraction: Annotated[float, Field(ge=0, lt=1)] = 0.02
    target_min_fraction: Annotated[float, Field(gt=0, lt=1)] = 0.002
    target_full_fraction: Annotated[float, Field(gt=0, le=1)] = 0.1
    target_max_distance_m: Positive = 8.0
    textureless_std: NonNegative = 10.0
    false_navigable_prob: Share = 0.3
    missed_target_prob: Share = 0.1
    score_noise_std: Share = 0.05
    descriptor_dim: Annotated[int, Field(ge=8, le=4096)] = 512
    descriptor_cell_m: Annotated[float, Field(gt=0, le=5)] = 0.5
    descriptor_stride_px: Annotated[int, Field(ge=1, le=64)] = 1
    truth_cell_m: Annotated[float, Field(gt=0, le=5)] = 0.5
    truth_gap_s: NonNegative = 3.0
    truth_min_cosine: Annotated[float, Field(gt=0, le=1)] = 0.85
    render_width: Annotated[int, Field(ge=32, le=4096)] = 160
    render_height: Annotated[int, Field(ge=32, le=4096)] = 120
    render_backend: Literal["auto", "egl", "tiny"] = "tiny"

    @model_validator(mode="after")
    def _ordered(self) -> OracleSettings:
        if self.open_distance_m <= self.blocked_distance_m:
            raise ValueError(
                f"open_distance_m {self.open_distance_m} must exceed "
                f"blocked_distance_m {self.blocked_distance_m}"
            )
        if self.target_full_fraction < self.target_min_fraction:
            raise ValueError("target_full_fraction must be at least target_min_fraction")
        return self


class Sim(Section):
    """The simulated world behind the sim devices (sim_hal/world, docs/sim.md)."""

    render_backend: Literal["auto", "egl", "tiny"] = "auto"
    mode: Literal["wire", "lockstep"] = "wire"
    time_step_s: Annotated[float, Field(gt=0, le=0.1)] = 0.01
    real_time_factor: NonNegative = 1.0
    seed: int = 0
    camera_rate_hz: Annotated[float, Field(gt=0, le=120)] = 10.0
    camera_forward_m: Annotated[float, Field(ge=0, le=2)] = 0.2
    lidar_height_m: Annotated[float, Field(gt=0, le=2)] = 0.15
    robot_height_m: Annotated[float, Field(gt=0, le=2)] = 0.25
    wall_height_m: Annotated[float, Field(gt=0, le=20)] = 2.0
    wall_cell_m: Annotated[float, Field(gt=0, le=1)] = 0.05
    wall_chunk_m: Annotated[float, Field(ge=0, le=100)] = 0.5
    cull_min_wall_boxes: Annotated[int, Field(ge=0)] = 2500
    render_worker: bool = True
    camera_latency_s: Annotated[float, Field(ge=0, le=1)] = 0.1
    unknown_cells: Literal["occupied", "free"] = "occupied"
    near_clip_m: Annotated[float, Field(gt=0, le=1)] = 0.01
    far_clip_m: Annotated[float, Field(gt=1, le=1000)] = 40.0
    clock_stall_timeout_s: Positive = 2.0
    max_contacts: Annotated[int, Field(ge=1, le=10_000_000)] = 10_000
    oracle: OracleSettings = OracleSettings()


class SimSettings(DeviceSettings):
    """What the simulated rover reads: the devices' sections, the world and the grid."""

    sim: Sim = Sim()
    pipeline: GridSettings = GridSettings()
