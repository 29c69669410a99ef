"""Schema of the rover YAML; ``default.yaml`` beside this file documents every key.

Each section is a frozen pydantic model that forbids unknown keys, so a typo
is an error naming the key instead of a silently ignored setting.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from hal.registry import parse_device
from hal.settings import (
    Fraction,
    GridSettings,
    NonNegative,
    Positive,
    Section,
)
from rover_fw.config.gcs_endpoint import parse_endpoint
from sim_hal.settings import SimSettings
from statemachine.settings import Ablation, Limits, LookAround, Mixer, TargetLock, Trap


def _device(kind: str) -> AfterValidator:
    def check(text: str) -> str:
        parse_device(kind, text)  # raises DeviceStringError(ValueError) naming what is accepted
        return text

    return AfterValidator(check)


class Devices(Section):
    esc: Annotated[str, _device("esc")] = "dronecan:socketcan:can0"
    fc: Annotated[str, _device("fc")] = "mavlink:/dev/ttyACM0:921600"
    camera: Annotated[str, _device("camera")] = "opencv:/dev/video0"
    lidar: Annotated[str, _device("lidar")] | None = "lds2d:LD06:/dev/ttyUSB0"
    clock: Annotated[str, _device("clock")] = "system"


class OdometrySettings(Section):
    wheel_rpm_std: Positive = 150.0
    heading_std_rad: Positive = 0.02
    yaw_rate_std_rad_s: Positive = 0.02
    accel_std_mps2: Positive = 1.0
    yaw_accel_std_rad_s2: Positive = 3.0
    max_dt_s: Positive = 0.5


class Pipeline(GridSettings):
    mode: Literal["concurrent", "sequential"] = "concurrent"
    perception: Literal["clip", "oracle", "auto"] = "clip"
    encoder: Literal["onnx", "torch"] = "onnx"
    model: str = "ViT-B-32"
    pretrained: str | None = "laion2b_s34b_b79k"
    weights: str | None = None
    precision: Literal["fp32", "fp16", "int8"] = "fp32"
    device: Literal["cpu", "cuda", "auto"] = "auto"
    control_rate_hz: Annotated[float, Field(ge=1, le=500)] = 50.0
    model_config_file: str | None = None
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


class RoverConfig(SimSettings):
    """The whole rover YAML: the device and simulation sections (inherited) and the rest."""

    devices: Devices = Devices()
    odometry: OdometrySettings = OdometrySettings()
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

    def with_devices(self, strings: dict[str, str]) -> RoverConfig:
        """This config with some device strings replaced (e.g. pointed at the sim rig)."""
        return self.model_copy(update={"devices": self.devices.model_copy(update=strings)})

    @model_validator(mode="after")
    def _lidar_present(self) -> RoverConfig:
        if self.supervisor.require_lidar and self.devices.lidar is None:
            raise ValueError(
                "devices.lidar is null but supervisor.require_lidar is true: "
                "the LiDAR kill-switch is mandatory unless explicitly disabled"
            )
        return self
