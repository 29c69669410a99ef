"""Settings of the devices and of the perception grid, shared by every layer.

These are the sections of the rover YAML that the drivers and the simulated devices
read; the application's full schema (:class:`rover_fw.config.schema.RoverConfig`)
extends :class:`DeviceSettings`, so a backend takes either. Each section is a frozen
pydantic model that forbids unknown keys, so a typo is an error naming the key
instead of a silently ignored setting.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


Positive = Annotated[float, Field(gt=0)]


NonNegative = Annotated[float, Field(ge=0)]


Fraction = Annotated[float, Field(gt=0, le=1)]


Share = Annotated[float, Field(ge=0, le=1)]  # like Fraction, but 0 allowed (e.g. a weight off)


Score = Annotated[float, Field(ge=-1, le=1)]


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


class GridSettings(Section):
    """The perception grid: rows (near..far) x columns (left..right) of overlapping tiles."""

    grid_rows: Annotated[int, Field(ge=1, le=8)] = 2
    grid_cols: Annotated[int, Field(ge=1, le=8)] = 3
    overlap: Annotated[float, Field(ge=0, lt=0.9)] = 0.2
    tile_resize: Literal["shortest", "squash"] = "shortest"


class DeviceSettings(Section):
    """What a device backend may read: its own section and the rover's geometry."""

    esc: Esc = Esc()
    fc: Fc = Fc()
    camera: CameraSettings = CameraSettings()
    lidar: LidarSettings = LidarSettings()
    geometry: Geometry = Geometry()
