"""Settings of the mission: limits, the motion mixer and each state behaviour.

Sections of the rover YAML (``default.yaml`` documents every key) that only the
state machine reads; :class:`MissionConfig` is the part of the rover config a
:class:`statemachine.mission.Mission` needs, so the state machine depends on
``hal`` alone.
"""

from __future__ import annotations

from typing import Annotated, Protocol

from pydantic import Field, model_validator

from hal.settings import Fraction, Geometry, NonNegative, Positive, Score, Section, Share


class Limits(Section):
    throttle_cap: Fraction = 0.2
    max_yaw_rate_rad_s: Annotated[float, Field(gt=0, le=20)] = 1.5
    distance_limit_m: Positive = 100.0
    time_limit_s: Positive = 900.0


class Mixer(Section):
    """Motion mixer: per-tile scores -> body velocity (docs/decision.md has the formula)."""

    row_decay: Annotated[float, Field(gt=0, le=1)] = 0.7
    familiarity_weight: NonNegative = 0.5
    std_low: NonNegative = 12.0
    std_penalty: NonNegative = 1.0
    temperature: Positive = 0.2
    yaw_gain: Positive = 1.5
    centering_gain: NonNegative = 0.25
    speed_fraction: Fraction = 0.5
    min_navigability: Annotated[float, Field(ge=-1, lt=1)] = -0.6
    ahead_min_navigability: Annotated[float, Field(ge=-1, lt=1)] | None = None
    stale_perception_s: Positive = 1.5


class Trap(Section):
    window_s: Positive = 5.0
    min_distance_m: Positive = 0.2
    halt_timeout_s: Positive = 2.0
    max_halts: Annotated[int, Field(ge=0, le=1000)] = 2
    settle_s: NonNegative = 0.5
    backup_distance_m: Annotated[float, Field(ge=0, le=5)] = 0.3
    backup_speed_m_s: Annotated[float, Field(gt=0, le=2)] = 0.25
    backup_timeout_s: Positive = 4.0


class LookAround(Section):
    yaw_rate_rad_s: Annotated[float, Field(gt=0, le=20)] = 0.8
    bin_deg: Annotated[float, Field(ge=1, le=45)] = 10.0
    sigma_deg: Annotated[float, Field(gt=0, le=180)] = 20.0
    deviation_reward: NonNegative = 0.5
    familiarity_weight: NonNegative = 0.5
    max_candidates: Annotated[int, Field(ge=1, le=36)] = 4
    min_separation_deg: Annotated[float, Field(ge=0, le=180)] = 30.0
    timeout_s: Positive = 30.0
    heading_tolerance_deg: Annotated[float, Field(gt=0, le=90)] = 8.0
    heading_gain: Positive = 2.0

    @model_validator(mode="after")
    def _bins_fill_circle(self) -> LookAround:
        bins = 360.0 / self.bin_deg
        if abs(bins - round(bins)) > 1e-9:
            raise ValueError(f"bin_deg {self.bin_deg} must divide 360 evenly")
        return self


class Trail(Section):
    """Where the rover drove, against which a look-around weighs each heading (trail.py)."""

    spacing_m: Positive = 0.1
    radius_m: Positive = 0.5
    step_m: Positive = 0.25
    reach_m: Positive = 3.0
    weight: Share = 0.8
    block_ahead_m: Positive = 0.6
    block_radius_m: Positive = 0.25
    block_weight: Share = 1.0
    stall_marks: bool = True

    @model_validator(mode="after")
    def _reach(self) -> Trail:
        if self.reach_m < self.radius_m + self.step_m:
            raise ValueError(
                f"reach_m {self.reach_m} must be at least radius_m + step_m "
                f"({self.radius_m + self.step_m})"
            )
        return self


class TargetLock(Section):
    detect_threshold: Score = 0.2
    detect_frames: Annotated[int, Field(ge=1, le=100)] = 2
    lost_threshold: Score = 0.1
    lost_timeout_s: Positive = 3.0
    success_threshold: Score = 0.6
    success_frames: Annotated[int, Field(ge=1, le=1000)] = 5
    success_range_m: Positive | None = 1.0
    approach_speed_fraction: Fraction = 0.3
    yaw_gain: Positive = 2.0
    search_yaw_rate_rad_s: NonNegative = 0.4
    target_gain: Positive = 2.0
    avoid_weight: NonNegative = 1.0
    steer_temperature: Positive = 0.2
    retry_after_trap_s: NonNegative = 10.0
    arrive_speed_fraction: Fraction = 0.3
    ahead_min_navigability: Annotated[float, Field(ge=-1, lt=1)] | None = None

    @model_validator(mode="after")
    def _hysteresis(self) -> TargetLock:
        if self.lost_threshold > self.detect_threshold:
            raise ValueError(
                f"lost_threshold {self.lost_threshold} must not exceed "
                f"detect_threshold {self.detect_threshold}"
            )
        return self


class BlankWalls(Section):
    column_std: NonNegative | None = None


class Ablation(Section):
    look_around: bool = True
    familiarity_fixed: Share | None = None


class CommandTimeout(Protocol):
    """How long a manual command stays valid (the supervisor's ``command_timeout_s``)."""

    @property
    def command_timeout_s(self) -> float: ...


class MissionConfig(Protocol):
    """The sections of the rover config the mission reads."""

    @property
    def geometry(self) -> Geometry: ...
    @property
    def limits(self) -> Limits: ...
    @property
    def mixer(self) -> Mixer: ...
    @property
    def trap(self) -> Trap: ...
    @property
    def look_around(self) -> LookAround: ...
    @property
    def trail(self) -> Trail: ...
    @property
    def target_lock(self) -> TargetLock: ...
    @property
    def blank_walls(self) -> BlankWalls: ...
    @property
    def ablation(self) -> Ablation: ...
    @property
    def supervisor(self) -> CommandTimeout: ...
