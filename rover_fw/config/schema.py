"""Schema of the rover YAML; ``default.yaml`` beside this file documents every key.

Each section is a frozen pydantic model that forbids unknown keys, so a typo
is an error naming the key instead of a silently ignored setting.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from hal.registry import parse_device
from rover_fw.runtime.gcs.endpoint import parse_endpoint


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def _device(kind: str) -> AfterValidator:
    def check(text: str) -> str:
        parse_device(kind, text)  # raises DeviceStringError(ValueError) naming what is accepted
        return text

    return AfterValidator(check)


Positive = Annotated[float, Field(gt=0)]
NonNegative = Annotated[float, Field(ge=0)]
Fraction = Annotated[float, Field(gt=0, le=1)]


class Devices(Section):
    esc: Annotated[str, _device("esc")] = "dronecan:socketcan:can0"
    fc: Annotated[str, _device("fc")] = "mavlink:/dev/ttyACM0:921600"
    camera: Annotated[str, _device("camera")] = "opencv:/dev/video0"
    lidar: Annotated[str, _device("lidar")] | None = "lds2d:LD06:/dev/ttyUSB0"
    clock: Annotated[str, _device("clock")] = "system"


class Esc(Section):
    wheel_ids: tuple[int, int, int, int] = (0, 1, 2, 3)
    wheel_direction: tuple[Literal[1, -1], Literal[1, -1], Literal[1, -1], Literal[1, -1]] = (
        1,
        -1,
        1,
        -1,
    )
    node_id: Annotated[int, Field(ge=1, le=127)] = 100
    command_rate_hz: Annotated[float, Field(ge=5, le=500)] = 50.0
    telemetry_timeout_s: Positive = 0.5
    command_hold_s: Positive = 0.5
    vesc_pole_pairs: Annotated[int, Field(ge=1, le=100)] = 7
    bus_retry_min_s: Positive = 0.05
    bus_retry_max_s: Positive = 2.0

    @model_validator(mode="after")
    def _distinct_ids(self) -> Esc:
        if len(set(self.wheel_ids)) != 4:
            raise ValueError(f"wheel_ids must be four distinct ESC ids, got {self.wheel_ids}")
        return self

    @model_validator(mode="after")
    def _retry_order(self) -> Esc:
        if self.bus_retry_max_s < self.bus_retry_min_s:
            raise ValueError(
                f"bus_retry_max_s {self.bus_retry_max_s} is below bus_retry_min_s "
                f"{self.bus_retry_min_s}"
            )
        return self


class Fc(Section):
    attitude_rate_hz: Annotated[float, Field(gt=0, le=400)] = 50.0
    imu_rate_hz: Annotated[float, Field(gt=0, le=400)] = 50.0
    link_timeout_s: Positive = 1.5
    system_id: Annotated[int, Field(ge=1, le=255)] = 1
    component_id: Annotated[int, Field(ge=0, le=255)] = 191
    imu_message: Literal["RAW_IMU", "SCALED_IMU", "HIGHRES_IMU"] = "RAW_IMU"
    heartbeat_rate_hz: Annotated[float, Field(ge=0.2, le=50)] = 1.0
    command_retries: Annotated[int, Field(ge=1, le=100)] = 5


class CameraSettings(Section):
    width: Annotated[int, Field(ge=32, le=8192)] = 640
    height: Annotated[int, Field(ge=32, le=8192)] = 480
    fps: Annotated[float, Field(gt=0, le=240)] = 15.0
    color_order: Literal["rgb", "bgr"] = "rgb"
    reopen_after_s: Positive = 2.0
    reopen_after_failures: Annotated[int, Field(ge=1, le=1000)] = 5
    open_timeout_s: Positive = 10.0


class LidarSettings(Section):
    mount_yaw_deg: Annotated[float, Field(ge=-180, le=180)] = 0.0
    min_range_m: NonNegative = 0.05
    max_range_m: Positive = 12.0
    restart_after_s: Positive = 2.0
    min_points_per_scan: Annotated[int, Field(ge=1, le=10000)] = 20


class OdometrySettings(Section):
    wheel_rpm_std: Positive = 150.0
    heading_std_rad: Positive = 0.02
    yaw_rate_std_rad_s: Positive = 0.02
    accel_std_mps2: Positive = 1.0
    yaw_accel_std_rad_s2: Positive = 3.0
    max_dt_s: Positive = 0.5


class Geometry(Section):
    drive: Literal["omni_x", "differential"] = "omni_x"
    wheel_radius_m: Annotated[float, Field(gt=0, le=1)] = 0.05
    gear_ratio: Annotated[float, Field(ge=1, le=1000)] = 16.0
    track_m: Annotated[float, Field(gt=0, le=5)] = 0.30
    wheelbase_m: Annotated[float, Field(gt=0, le=5)] = 0.30
    max_motor_rpm: Annotated[float, Field(gt=0, le=200000)] = 30000.0
    robot_radius_m: Annotated[float, Field(gt=0, le=5)] = 0.22
    camera_height_m: Annotated[float, Field(ge=0, le=5)] = 0.30
    camera_hfov_deg: Annotated[float, Field(gt=10, lt=180)] = 90.0
    camera_pitch_deg: Annotated[float, Field(ge=-45, le=45)] = 0.0


class Limits(Section):
    throttle_cap: Fraction = 0.2
    max_yaw_rate_rad_s: Annotated[float, Field(gt=0, le=20)] = 1.5
    distance_limit_m: Positive = 100.0
    time_limit_s: Positive = 900.0


class Pipeline(Section):
    mode: Literal["concurrent", "sequential"] = "concurrent"
    perception: Literal["clip", "oracle", "auto"] = "clip"
    grid_rows: Annotated[int, Field(ge=1, le=8)] = 2
    grid_cols: Annotated[int, Field(ge=1, le=8)] = 3
    overlap: Annotated[float, Field(ge=0, lt=0.9)] = 0.2
    encoder: Literal["onnx", "torch"] = "onnx"
    model: str = "ViT-B-32"
    pretrained: str | None = "laion2b_s34b_b79k"
    weights: str | None = None
    precision: Literal["fp32", "fp16", "int8"] = "fp32"
    device: Literal["cpu", "cuda", "auto"] = "auto"
    control_rate_hz: Annotated[float, Field(ge=1, le=500)] = 50.0
    model_config_file: str | None = None
    tile_resize: Literal["shortest", "squash"] = "shortest"
    encoder_threads: Annotated[int, Field(ge=1, le=256)] | None = None


class Prompts(Section):
    navigability: str = "builtin:navigability"
    target: str | None = None
    target_text: str | None = None
    cache_dir: str = "~/.cache/rover-fw/text-embeddings"
    temperature: Positive = 100.0


class Familiarity(Section):
    """Familiarity database of place embeddings (docs/perception.md has the formulas)."""

    threshold: Annotated[float, Field(gt=-1, le=1)] = 0.85
    floor: Annotated[float, Field(ge=-1, lt=1)] = 0.7
    merge: Literal["count", "rolling"] = "count"
    rolling_lambda: Fraction = 0.2
    capacity: Annotated[int, Field(ge=1, le=1_000_000)] = 512
    half_life_s: Positive | None = 300.0
    min_strength: Annotated[float, Field(ge=0, lt=1)] = 0.05
    min_std: NonNegative = 4.0

    @model_validator(mode="after")
    def _floor_below_threshold(self) -> Familiarity:
        if self.floor >= self.threshold:
            raise ValueError(f"floor {self.floor} must be below threshold {self.threshold}")
        return self


class Supervisor(Section):
    halt_distance_m: Positive = 0.35
    corridor_margin_m: NonNegative = 0.05
    command_timeout_s: Positive = 0.5
    fc_timeout_s: Positive = 1.0
    esc_timeout_s: Positive = 0.5
    lidar_timeout_s: Positive = 0.5
    require_lidar: bool = True
    resume_clear_s: NonNegative = 0.5
    brake_decel_m_s2: Positive = 2.0
    lidar_min_valid_fraction: Annotated[float, Field(ge=0, le=1)] = 0.05
    spin_tolerance_m: Annotated[float, Field(ge=0, le=0.5)] = 0.02


class Recorder(Section):
    """Mission recording (MCAP, docs/safety.md says how to view one in Foxglove)."""

    enabled: bool = True
    folder: str = "recordings"
    jpeg_quality: Annotated[int, Field(ge=1, le=100)] = 80
    chunk_size_bytes: Annotated[int, Field(ge=1024, le=64 * 1024 * 1024)] = 65536
    flush_interval_s: Positive = 0.5
    fsync: bool = True
    queue_size: Annotated[int, Field(ge=8, le=1_000_000)] = 1024
    max_pending_frames: Annotated[int, Field(ge=1, le=1000)] = 4


Score = Annotated[float, Field(ge=-1, le=1)]


class Mixer(Section):
    """Motion mixer: per-tile scores -> body velocity (docs/decision.md has the formula)."""

    row_decay: Annotated[float, Field(gt=0, le=1)] = 0.7
    familiarity_weight: NonNegative = 0.5
    std_low: NonNegative = 12.0
    std_penalty: NonNegative = 1.0
    temperature: Positive = 0.2
    yaw_gain: Positive = 1.5
    centering_gain: NonNegative = 0.5
    speed_fraction: Fraction = 0.5
    min_navigability: Annotated[float, Field(ge=-1, lt=1)] = 0.0
    stale_perception_s: Positive = 1.5


class Trap(Section):
    window_s: Positive = 5.0
    min_distance_m: Positive = 0.2
    halt_timeout_s: Positive = 2.0
    max_halts: Annotated[int, Field(ge=0, le=1000)] = 3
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


class TargetLock(Section):
    detect_threshold: Score = 0.2
    detect_frames: Annotated[int, Field(ge=1, le=100)] = 2
    lost_threshold: Score = 0.1
    lost_timeout_s: Positive = 3.0
    success_threshold: Score = 0.3
    success_frames: Annotated[int, Field(ge=1, le=1000)] = 5
    success_range_m: Positive | None = 1.0
    approach_speed_fraction: Fraction = 0.3
    yaw_gain: Positive = 2.0
    search_yaw_rate_rad_s: NonNegative = 0.4

    @model_validator(mode="after")
    def _hysteresis(self) -> TargetLock:
        if self.lost_threshold > self.detect_threshold:
            raise ValueError(
                f"lost_threshold {self.lost_threshold} must not exceed "
                f"detect_threshold {self.detect_threshold}"
            )
        return self


class Ablation(Section):
    look_around: bool = True
    familiarity_fixed: Annotated[float, Field(ge=0, le=1)] | None = None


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
    false_navigable_prob: Annotated[float, Field(ge=0, le=1)] = 0.3
    missed_target_prob: Annotated[float, Field(ge=0, le=1)] = 0.1
    score_noise_std: Annotated[float, Field(ge=0, le=1)] = 0.05
    descriptor_dim: Annotated[int, Field(ge=8, le=4096)] = 512
    descriptor_length_m: Positive = 1.5
    descriptor_heading_rad: Positive = 0.8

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
    time_step_s: Annotated[float, Field(gt=0, le=0.1)] = 0.01
    real_time_factor: NonNegative = 1.0
    seed: int = 0
    camera_rate_hz: Annotated[float, Field(gt=0, le=120)] = 10.0
    camera_forward_m: Annotated[float, Field(ge=0, le=2)] = 0.2
    lidar_height_m: Annotated[float, Field(gt=0, le=2)] = 0.15
    robot_height_m: Annotated[float, Field(gt=0, le=2)] = 0.25
    wall_height_m: Annotated[float, Field(gt=0, le=20)] = 2.0
    wall_cell_m: Annotated[float, Field(gt=0, le=1)] = 0.05
    unknown_cells: Literal["occupied", "free"] = "occupied"
    near_clip_m: Annotated[float, Field(gt=0, le=1)] = 0.01
    far_clip_m: Annotated[float, Field(gt=1, le=1000)] = 40.0
    clock_stall_timeout_s: Positive = 2.0
    max_contacts: Annotated[int, Field(ge=1, le=10_000_000)] = 10_000
    oracle: OracleSettings = OracleSettings()


def _gcs_endpoint(text: str) -> str:
    parse_endpoint(text)  # raises EndpointError(ValueError) naming the accepted forms
    return text


def _signing_key(text: str) -> str:
    digits = all(c in "0123456789abcdefABCDEF" for c in text)
    if not text or (digits and len(text) != 64):
        raise ValueError(f"a hex key needs exactly 64 hex digits (32 bytes), got {len(text)}")
    return text


class Gcs(Section):
    endpoint: Annotated[str, AfterValidator(_gcs_endpoint)] | None = "udpout:127.0.0.1:14550"
    system_id: Annotated[int, Field(ge=1, le=255)] = 1
    component_id: Annotated[int, Field(ge=1, le=255)] = 1
    heartbeat_rate_hz: Annotated[float, Field(ge=0.2, le=50)] = 1.0
    telemetry_rate_hz: Annotated[float, Field(gt=0, le=100)] = 5.0
    signing_key: Annotated[str, AfterValidator(_signing_key)] | None = None
    link_id: Annotated[int, Field(ge=0, le=255)] = 0
    manual_timeout_s: Positive = 0.5
    manual_max_speed_m_s: Annotated[float, Field(gt=0, le=10)] = 0.5
    manual_max_yaw_rate_rad_s: Annotated[float, Field(gt=0, le=20)] = 1.0


class RoverConfig(Section):
    devices: Devices = Devices()
    esc: Esc = Esc()
    fc: Fc = Fc()
    camera: CameraSettings = CameraSettings()
    lidar: LidarSettings = LidarSettings()
    odometry: OdometrySettings = OdometrySettings()
    geometry: Geometry = Geometry()
    limits: Limits = Limits()
    pipeline: Pipeline = Pipeline()
    prompts: Prompts = Prompts()
    familiarity: Familiarity = Familiarity()
    supervisor: Supervisor = Supervisor()
    recorder: Recorder = Recorder()
    mixer: Mixer = Mixer()
    trap: Trap = Trap()
    look_around: LookAround = LookAround()
    target_lock: TargetLock = TargetLock()
    ablation: Ablation = Ablation()
    gcs: Gcs = Gcs()
    sim: Sim = Sim()

    @model_validator(mode="after")
    def _lidar_present(self) -> RoverConfig:
        if self.supervisor.require_lidar and self.devices.lidar is None:
            raise ValueError(
                "devices.lidar is null but supervisor.require_lidar is true: "
                "the LiDAR kill-switch is mandatory unless explicitly disabled"
            )
        return self
