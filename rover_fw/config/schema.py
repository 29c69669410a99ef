"""Schema of the rover YAML; ``default.yaml`` beside this file documents every key.

Each section is a frozen pydantic model that forbids unknown keys, so a typo
is an error naming the key instead of a silently ignored setting.
"""

from __future__ import annotations

import ipaddress
import re
from typing import Annotated, Literal

from pydantic import AfterValidator, Field, model_validator

from hal.registry import parse_device
from hal.settings import (
    Fraction,
    GridSettings,
    NonNegative,
    Positive,
    Section,
    Share,
)
from rover_fw.config.gcs_endpoint import parse_endpoint
from sim_hal.settings import SimSettings
from statemachine.settings import (
    Ablation,
    BlankWalls,
    Limits,
    LookAround,
    Mixer,
    TargetLock,
    Trail,
    Trap,
)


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
    mode: Literal["auto", "concurrent", "sequential"] = "auto"
    perception: Literal["clip", "oracle", "auto"] = "clip"
    encoder: Literal["auto", "onnx", "openvino", "torch"] = "auto"
    model: str = "ViT-B-32"
    pretrained: str | None = "laion2b_s34b_b79k"
    weights: str | None = None
    precision: Literal["auto", "fp32", "fp16", "bf16", "int8", "int8-static"] = "auto"
    device: Literal["cpu", "cuda", "auto"] = "auto"
    control_rate_hz: Annotated[float, Field(ge=1, le=500)] = 50.0
    model_config_file: str | None = None
    encoder_threads: Annotated[int, Field(ge=1, le=256)] | None = None
    slicer_threads: Annotated[int, Field(ge=1, le=256)] | None = 1
    min_agreement: Annotated[float, Field(gt=0, le=1)] = 0.999
    auto_cache: str | None = "~/.cache/rover-fw/encoder-choice.json"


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
    settle_s: NonNegative = 3.0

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
    lidar_min_valid_fraction: Share = 0.05
    spin_tolerance_m: Annotated[float, Field(ge=0, le=0.5)] = 0.02


class Recorder(Section):
    """Mission recording (MCAP; docs/recording.md: channels, profiles, viewing)."""

    enabled: bool = True
    profile: Literal["foxglove", "ros2"] = "foxglove"
    log_level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    folder: str = "recordings"
    jpeg_quality: Annotated[int, Field(ge=1, le=100)] = 80
    chunk_size_bytes: Annotated[int, Field(ge=1024, le=64 * 1024 * 1024)] = 65536
    flush_interval_s: Positive = 0.5
    fsync: bool = True
    queue_size: Annotated[int, Field(ge=8, le=1_000_000)] = 1024
    max_pending_frames: Annotated[int, Field(ge=1, le=1000)] = 4


class LiveView(Section):
    """Foxglove WebSocket server of the recorder's channels (docs/recording.md, "Live view")."""

    enabled: bool | None = None  # None: on in rover-fw sim, off in rover-fw run
    host: str = "127.0.0.1"
    port: Annotated[int, Field(ge=0, le=65535)] = 8765
    backlog: Annotated[int, Field(ge=1, le=100_000)] = 256


def _gcs_endpoint(text: str) -> str:
    parse_endpoint(text)  # raises EndpointError(ValueError) naming the accepted forms
    return text


def _signing_key(text: str) -> str:
    digits = all(c in "0123456789abcdefABCDEF" for c in text)
    if not text or (digits and len(text) != 64):
        raise ValueError(f"a hex key needs exactly 64 hex digits (32 bytes), got {len(text)}")
    return text


def _peer(text: str) -> str:
    host, sep, port = text.partition(":")
    try:
        canonical = str(ipaddress.IPv4Address(host)) == host
    except ipaddress.AddressValueError:
        canonical = False
    if not canonical or (sep and not (port.isdigit() and 0 < int(port) < 65536)):
        raise ValueError(f"{text!r} is not IP or IP:PORT (IPv4, e.g. 192.168.1.20:14550)")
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
    allowed_system_ids: Annotated[
        tuple[Annotated[int, Field(ge=1, le=255)], ...], Field(min_length=1)
    ] = (255,)
    allowed_peers: tuple[Annotated[str, AfterValidator(_peer)], ...] = ()

    @model_validator(mode="after")
    def _peers_need_udp(self) -> Gcs:
        udp = self.endpoint is not None and parse_endpoint(self.endpoint).datagram
        if self.allowed_peers and not udp:
            raise ValueError(
                "allowed_peers applies to udpin/udpout endpoints only (tcp and serial have one "
                "peer: the endpoint; on tcpin, use signing_key)"
            )
        return self


_USB_ID = re.compile(r"[0-9a-f]{4}:([0-9a-f]{4}|\*)(:[^\s\"]+)?")


def _usb_id(text: str) -> str:
    if not _USB_ID.fullmatch(text):
        raise ValueError(
            f"{text!r} is not VENDOR:PRODUCT[:SERIAL] (4 lower-case hex digits each, "
            "PRODUCT may be *), e.g. 10c4:ea60"
        )
    return text


UsbId = Annotated[str, AfterValidator(_usb_id)]


class Deploy(Section):
    """How ``rover-fw install`` sets the rover's system up (docs/deploying.md)."""

    user: Annotated[str, Field(pattern=r"^[a-z_][a-z0-9_-]{0,30}$")] = "rover-fw"
    extra_groups: tuple[Annotated[str, Field(pattern=r"^[a-z_][a-z0-9_-]{0,30}$")], ...] = ()
    can_bitrate: Annotated[int, Field(ge=10_000, le=1_000_000)] = 1_000_000
    can_restart_ms: Annotated[int, Field(ge=0, le=60_000)] = 100
    fc_usb: tuple[UsbId, ...] = ("1209:5741", "2dae:*", "26ac:*")
    lidar_usb: tuple[UsbId, ...] = ("10c4:ea60",)
    watchdog_s: Annotated[float, Field(ge=1, le=600)] = 3.0
    recordings_budget_gb: Positive = 20.0
    min_free_gb: NonNegative = 2.0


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
    live_view: LiveView = LiveView()
    mixer: Mixer = Mixer()
    trap: Trap = Trap()
    look_around: LookAround = LookAround()
    trail: Trail = Trail()
    target_lock: TargetLock = TargetLock()
    blank_walls: BlankWalls = BlankWalls()
    ablation: Ablation = Ablation()
    gcs: Gcs = Gcs()
    deploy: Deploy = Deploy()

    def with_live_view_default(self, enabled: bool) -> RoverConfig:
        """``live_view.enabled`` decided: as the file says, else ``enabled`` (sim: on)."""
        if self.live_view.enabled is not None:
            return self
        return self.model_copy(
            update={"live_view": self.live_view.model_copy(update={"enabled": enabled})}
        )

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
