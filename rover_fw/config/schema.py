"""Schema of the rover YAML; ``default.yaml`` beside this file documents every key.

Each section is a frozen pydantic model that forbids unknown keys, so a typo
is an error naming the key instead of a silently ignored setting.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, model_validator

from hal.registry import parse_device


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

    @model_validator(mode="after")
    def _distinct_ids(self) -> Esc:
        if len(set(self.wheel_ids)) != 4:
            raise ValueError(f"wheel_ids must be four distinct ESC ids, got {self.wheel_ids}")
        return self


class Fc(Section):
    attitude_rate_hz: Annotated[float, Field(gt=0, le=400)] = 50.0
    imu_rate_hz: Annotated[float, Field(gt=0, le=400)] = 50.0
    link_timeout_s: Positive = 1.5
    system_id: Annotated[int, Field(ge=1, le=255)] = 1
    component_id: Annotated[int, Field(ge=0, le=255)] = 191


class CameraSettings(Section):
    width: Annotated[int, Field(ge=32, le=8192)] = 640
    height: Annotated[int, Field(ge=32, le=8192)] = 480
    fps: Annotated[float, Field(gt=0, le=240)] = 15.0
    color_order: Literal["rgb", "bgr"] = "rgb"
    reopen_after_s: Positive = 2.0


class LidarSettings(Section):
    mount_yaw_deg: Annotated[float, Field(ge=-180, le=180)] = 0.0
    min_range_m: NonNegative = 0.05
    max_range_m: Positive = 12.0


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


class Prompts(Section):
    navigability: str = "builtin:navigability"
    target: str | None = None
    target_text: str | None = None
    cache_dir: str = "~/.cache/rover-fw/text-embeddings"


class Supervisor(Section):
    halt_distance_m: Positive = 0.35
    corridor_margin_m: NonNegative = 0.05
    command_timeout_s: Positive = 0.5
    fc_timeout_s: Positive = 1.0
    esc_timeout_s: Positive = 0.5
    lidar_timeout_s: Positive = 0.5
    require_lidar: bool = True
    resume_clear_s: NonNegative = 0.5


class RoverConfig(Section):
    devices: Devices = Devices()
    esc: Esc = Esc()
    fc: Fc = Fc()
    camera: CameraSettings = CameraSettings()
    lidar: LidarSettings = LidarSettings()
    geometry: Geometry = Geometry()
    limits: Limits = Limits()
    pipeline: Pipeline = Pipeline()
    prompts: Prompts = Prompts()
    supervisor: Supervisor = Supervisor()

    @model_validator(mode="after")
    def _lidar_present(self) -> RoverConfig:
        if self.supervisor.require_lidar and self.devices.lidar is None:
            raise ValueError(
                "devices.lidar is null but supervisor.require_lidar is true: "
                "the LiDAR kill-switch is mandatory unless explicitly disabled"
            )
        return self
