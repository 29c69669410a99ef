"""Every device scheme: accepted strings parse to the right arguments, bad ones name the fix."""

from __future__ import annotations

import pytest

from hal import registry
from hal.devicestring import DeviceSpec, DeviceStringError
from hal.registry import BackendUnavailableError, Scheme, build_device, parse_device

GOOD = [
    ("esc", "dronecan:socketcan:can0", {"interface": "socketcan", "channel": "can0"}),
    ("esc", "dronecan:virtual:bus0?node_id=42", {"interface": "virtual", "channel": "bus0"}),
    (
        "esc",
        "dronecan:udp_multicast:239.74.163.2",
        {"interface": "udp_multicast", "channel": "239.74.163.2"},
    ),
    ("esc", "vesc:virtual:bus0", {"interface": "virtual", "channel": "bus0"}),
    ("esc", "vesc:socketcan:vcan0", {"interface": "socketcan", "channel": "vcan0"}),
    (
        "fc",
        "mavlink:udpin:127.0.0.1:14550",
        {"transport": "udpin", "host": "127.0.0.1", "port": 14550},
    ),
    ("fc", "mavlink:tcp:[::1]:5760", {"transport": "tcp", "host": "::1", "port": 5760}),
    (
        "fc",
        "mavlink:/dev/ttyACM0:921600",
        {"transport": "serial", "device": "/dev/ttyACM0", "baud": 921600},
    ),
    ("fc", "mavlink:COM3:57600", {"transport": "serial", "device": "COM3", "baud": 57600}),
    ("camera", "genicam:/opt/sim/TLSimu.cti", {"producer": "/opt/sim/TLSimu.cti"}),
    ("camera", "opencv:/dev/video0", {"source": "/dev/video0", "api": "device"}),
    ("camera", "opencv:2", {"source": 2, "api": "device"}),
    ("camera", "opencv:run1.mp4", {"source": "run1.mp4", "api": "file"}),
    (
        "camera",
        "opencv:gst:videotestsrc ! appsink",
        {"source": "videotestsrc ! appsink", "api": "gstreamer"},
    ),
    ("camera", "sim:front", {"name": "front"}),
    ("lidar", "lds2d:LD06:/dev/ttyUSB0", {"model": "LD06", "port": "/dev/ttyUSB0"}),
    (
        "lidar",
        "lds2d:RPLIDAR_A1:/dev/ttyUSB1:115200",
        {"model": "RPLIDAR_A1", "port": "/dev/ttyUSB1", "baud": 115200},
    ),
    ("clock", "system", {}),
    ("clock", "sim", {}),
    ("esc", "sim", {}),
    ("fc", "sim", {}),
    ("lidar", "sim", {}),
]

BAD = [
    ("esc", "canopen:socketcan:can0", "unknown esc scheme 'canopen'"),
    ("esc", "dronecan:pcan:PCAN_USBBUS1", "CAN interface 'pcan' is not one of"),
    ("esc", "dronecan:socketcan", "missing CAN channel"),
    ("esc", "vesc:virtual:", "missing CAN channel"),
    ("esc", "dronecan:virtual:bus0?node_id", "key=value"),
    ("fc", "mavlink:udpin:127.0.0.1", "needs HOST:PORT"),
    ("fc", "mavlink:udpin:127.0.0.1:99999", "not a number in 1..65535"),
    ("fc", "mavlink:ttyACM0:921600", "neither a network transport nor a serial device"),
    ("fc", "mavlink:/dev/ttyACM0:fast", "baud rate 'fast'"),
    ("fc", "px4:/dev/ttyACM0:921600", "unknown fc scheme 'px4'"),
    ("camera", "genicam:/opt/sim/TLSimu.so", "is not a GenTL producer"),
    ("camera", "opencv:", "missing source"),
    ("camera", "opencv:gst: ", "empty GStreamer pipeline"),
    ("camera", "sim:", "missing name"),
    ("lidar", "lds2d:LD06", "expected a model and a serial port"),
    ("lidar", "lds2d:LD06:/dev/ttyUSB0:fast", "baud rate 'fast'"),
    ("clock", "system:now", "unexpected 'now'"),
    ("clock", "", "empty clock device string"),
]


@pytest.mark.parametrize(("kind", "text", "args"), GOOD)
def test_accepted_strings_parse(kind: str, text: str, args: dict) -> None:
    spec = parse_device(kind, text)
    assert spec.kind == kind
    assert spec.scheme == text.split(":", 1)[0]
    assert dict(spec.args) == args
    assert spec.text == text


@pytest.mark.parametrize(("kind", "text", "message"), BAD)
def test_malformed_strings_name_the_problem_and_the_syntax(
    kind: str, text: str, message: str
) -> None:
    with pytest.raises(DeviceStringError) as err:
        parse_device(kind, text)
    assert message in str(err.value)
    assert "expected" in str(err.value) or "accepted" in str(err.value)


def test_unknown_scheme_lists_everything_accepted_for_the_kind() -> None:
    with pytest.raises(DeviceStringError) as err:
        parse_device("esc", "kangaroo:x")
    for scheme in registry.schemes("esc"):
        assert scheme.syntax in str(err.value)


def test_every_kind_has_schemes_and_every_scheme_has_a_test() -> None:
    tested = {(k, t.split(":", 1)[0]) for k, t, _ in GOOD}
    declared = {(s.kind, s.name) for s in registry.schemes()}
    assert declared == tested
    assert {k for k, _ in declared} == set(registry.KINDS)


def test_every_example_parses() -> None:
    for scheme in registry.schemes():
        assert parse_device(scheme.kind, scheme.example).scheme == scheme.name


def test_options_are_kept_and_converted_by_the_backend() -> None:
    spec = parse_device("esc", "dronecan:virtual:bus0?node_id=42&bitrate=1000000")
    assert spec.int_option("node_id", 100) == 42
    assert spec.int_option("missing", 7) == 7
    bad = parse_device("esc", "dronecan:virtual:bus0?node_id=x")
    with pytest.raises(DeviceStringError, match="node_id='x' is not an integer"):
        bad.int_option("node_id", 100)


def test_duplicate_option_rejected() -> None:
    with pytest.raises(DeviceStringError, match="given twice"):
        parse_device("esc", "dronecan:virtual:bus0?node_id=1&node_id=2")


def test_unknown_kind_rejected() -> None:
    with pytest.raises(DeviceStringError, match="unknown device kind 'radar'"):
        parse_device("radar", "x:y")


class _Recorder:
    def __init__(self, spec: DeviceSpec, context: dict) -> None:
        self.spec = spec
        self.context = context

    @classmethod
    def from_spec(cls, spec: DeviceSpec, **context: object) -> _Recorder:
        return cls(spec, context)


def test_build_device_imports_the_backend_lazily_and_passes_context() -> None:
    registry.register(
        Scheme("lidar", "fake", "fake:X", "fake:a", lambda t, r: {"x": r}, f"{__name__}:_Recorder")
    )
    try:
        device = build_device("lidar", "fake:abc", clock="c")
        assert isinstance(device, _Recorder)
        assert device.spec.args == {"x": "abc"}
        assert device.context == {"clock": "c"}
    finally:
        registry.unregister("lidar", "fake")


def test_missing_backend_module_is_a_clear_error() -> None:
    registry.register(
        Scheme("lidar", "ghost", "ghost", "ghost", lambda t, r: {}, "no_such_pkg.mod:Cls")
    )
    try:
        with pytest.raises(BackendUnavailableError, match="no_such_pkg.mod"):
            build_device("lidar", "ghost")
    finally:
        registry.unregister("lidar", "ghost")


def test_system_clock_builds_and_is_monotonic() -> None:
    clock = build_device("clock", "system")
    a = clock.now()
    clock.sleep(0.001)
    assert clock.now() > a


def test_hal_imports_no_backend() -> None:
    import subprocess
    import sys

    code = (
        "import sys, hal, hal.registry; "
        "bad=[m for m in ('can','dronecan','pymavlink','lds2d','harvesters','cv2','pybullet',"
        "'torch','onnxruntime','drivers','sim_hal') if m in sys.modules]; print(bad)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"
