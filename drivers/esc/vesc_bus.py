"""VESC CAN backend: ``SET_RPM`` out at a fixed rate, ``STATUS_1/4/5`` in.

Wheel ``w`` is the VESC with CAN id ``esc.wheel_ids[w]`` (or ``?ids=a,b,c,d``).
Throttle x direction x ``geometry.max_motor_rpm`` x ``esc.vesc_pole_pairs`` is the
ERPM sent. Telemetry per wheel: rpm from STATUS_1 (ERPM / pole pairs, rover-forward
sign), input current and FET temperature from STATUS_4, input voltage from
STATUS_5 (NaN until the first of each arrived); its stamp and timeout follow
STATUS_1. VESC status frames carry no fault counter, so ``error_count`` counts the
frames from that controller this driver rejected as malformed.
"""

from __future__ import annotations

import dataclasses
import math
import time

import can

from drivers.esc import vesc_protocol as vp
from drivers.esc.can_esc_bus import CanEscBus
from drivers.esc.can_link import CanLink
from drivers.esc.link_from_spec import check_options, link_from_spec
from hal.devicestring import DeviceSpec, DeviceStringError
from hal.interfaces import Clock
from hal.settings import DeviceSettings, Esc, Geometry
from hal.types import EscTelemetry

#: Frames decoded per service call before the command tick gets its turn.
RX_BUDGET = 64


@dataclasses.dataclass
class _WheelState:
    voltage: float = math.nan
    current_in: float = math.nan
    temp_fet_c: float = math.nan
    rejected: int = 0


def parse_ids(spec: DeviceSpec, default: tuple[int, int, int, int]) -> tuple[int, int, int, int]:
    """The ``?ids=a,b,c,d`` option as four distinct VESC controller ids (0..254)."""
    raw = spec.option("ids")
    if raw is None:
        ids = default
    else:
        try:
            ids = tuple(int(part, 0) for part in raw.split(","))  # type: ignore[assignment]
        except ValueError:
            raise DeviceStringError(
                f"{spec.text!r}: ids={raw!r} is not four comma-separated integers"
            ) from None
    if len(ids) != 4 or len(set(ids)) != 4:
        raise DeviceStringError(f"{spec.text!r}: ids must be four distinct VESC ids, got {ids}")
    bad = [i for i in ids if not 0 <= i < vp.BROADCAST_ID]
    if bad:
        raise DeviceStringError(f"{spec.text!r}: VESC ids {bad} are not in 0..254")
    return ids


class VescEscBus(CanEscBus):
    """Four VESCs on one CAN bus; build with :meth:`from_spec` from ``vesc:IFACE:CH``."""

    def __init__(
        self,
        link: CanLink,
        esc: Esc,
        geometry: Geometry,
        clock: Clock | None = None,
        *,
        controller_ids: tuple[int, int, int, int] | None = None,
        name: str = "vesc-esc",
    ) -> None:
        ids = esc.wheel_ids if controller_ids is None else controller_ids
        if len(set(ids)) != 4 or any(not 0 <= i < vp.BROADCAST_ID for i in ids):
            link.close()
            raise ValueError(f"VESC controller ids must be four distinct ids in 0..254, got {ids}")
        super().__init__(link, esc, geometry, clock, name=name)
        self.controller_ids = tuple(ids)
        self.pole_pairs = esc.vesc_pole_pairs
        self._wheel_of = {cid: wheel for wheel, cid in enumerate(ids)}
        self._state = [_WheelState() for _ in ids]
        self._start()

    @classmethod
    def from_spec(
        cls,
        spec: DeviceSpec,
        config: DeviceSettings | None = None,
        clock: Clock | None = None,
        **_: object,
    ) -> VescEscBus:
        """``vesc:{socketcan|virtual|udp_multicast}:CHANNEL[?ids=1,2,3,4&port=P]``."""
        config = config if config is not None else DeviceSettings()
        check_options(spec, ("ids",))
        ids = parse_ids(spec, config.esc.wheel_ids)
        link = link_from_spec(spec, config.esc, "vesc-esc")
        return cls(link, config.esc, config.geometry, clock, controller_ids=ids)

    def erpm(self, wheel: int, throttle: float) -> int:
        """The SET_RPM value for a rover-forward ``throttle`` of ``wheel``."""
        motor_rpm = throttle * self.esc.wheel_direction[wheel] * self.geometry.max_motor_rpm
        return round(motor_rpm * self.pole_pairs)

    def _transmit(self, throttle: tuple[float, float, float, float]) -> None:
        for wheel, value in enumerate(throttle):
            self.link.send(vp.encode_set_rpm(self.controller_ids[wheel], self.erpm(wheel, value)))

    def _service(self, deadline: float) -> None:
        msg = self.link.recv(max(0.0, deadline - time.monotonic()))
        handled = 0
        while msg is not None:
            self._on_frame(msg)
            handled += 1
            if handled >= RX_BUDGET:
                return
            msg = self.link.recv(0.0)

    def _on_frame(self, msg: can.Message) -> None:
        try:
            packet = vp.decode(msg)
        except vp.VescFrameError as exc:
            self.health.error(exc.kind, f"{self.name}: {exc}")
            wheel = self._wheel_of.get(msg.arbitration_id & 0xFF)
            if exc.kind == "bad_length" and wheel is not None:
                self._state[wheel].rejected += 1
                self._refresh(wheel, self._state[wheel])
            return
        wheel = self._wheel_of.get(packet.controller_id)
        if isinstance(packet, vp.OtherPacket | vp.SetRpm):
            # commands (ours echoed by udp_multicast, or another master's) and unused statuses
            self.health.count("vesc_other")
            return
        if wheel is None:
            self.health.error(
                "unknown_controller",
                f"{self.name}: status from VESC {packet.controller_id}, not one of "
                f"{self.controller_ids}",
            )
            return
        state = self._state[wheel]
        if isinstance(packet, vp.Status1):
            self._store(
                wheel,
                EscTelemetry(
                    wheel=wheel,
                    rpm=packet.erpm / self.pole_pairs * self.esc.wheel_direction[wheel],
                    voltage=state.voltage,
                    current=state.current_in,
                    temperature_c=state.temp_fet_c,
                    error_count=state.rejected,
                    stamp=self.clock.now(),
                ),
            )
            return
        if isinstance(packet, vp.Status4):
            state.current_in = packet.current_in
            state.temp_fet_c = packet.temp_fet_c
        else:
            state.voltage = packet.voltage_in
        self._refresh(wheel, state)

    def _refresh(self, wheel: int, state: _WheelState) -> None:
        """Fold the slower statuses into the wheel's newest telemetry, keeping its stamp."""
        with self._lock:
            latest = self._latest[wheel]
            if latest is not None:
                self._latest[wheel] = dataclasses.replace(
                    latest,
                    voltage=state.voltage,
                    current=state.current_in,
                    temperature_c=state.temp_fet_c,
                    error_count=state.rejected,
                )
