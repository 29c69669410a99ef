"""Simulated VESCs: obey ``SET_RPM``, broadcast ``STATUS_1``, ``STATUS_4``, ``STATUS_5``.

Each id in ``params.esc_ids`` is one VESC controller id. ``SET_RPM`` ERPM /
``pole_pairs`` is the motor setpoint. A VESC's CAN statuses have no fault counter,
so :meth:`report_errors` makes the controller emit that many truncated STATUS_1
frames (7 bytes) instead, which a correct driver rejects and counts.
"""

from __future__ import annotations

import time

import can

from drivers.esc import vesc_protocol as vp
from drivers.esc.can_link import BusOpener
from hal.interfaces import Clock
from sim_hal.esc.motor import MotorState
from sim_hal.esc.node import SimEscNode, SimEscParams

#: Frames handled per service call before physics and statuses get their turn.
RX_BUDGET = 64
#: Commutation steps per electrical revolution the VESC tachometer counts.
TACHO_STEPS_PER_EREV = 6


class SimVescNode(SimEscNode):
    """A set of VESCs on the far side of the bus; call :meth:`start` to run it."""

    def __init__(
        self,
        opener: BusOpener,
        params: SimEscParams | None = None,
        clock: Clock | None = None,
        *,
        pole_pairs: int = 7,
        name: str = "sim-vesc",
    ) -> None:
        super().__init__(opener, params, clock, name=name)
        bad = [i for i in self.params.esc_ids if not 0 <= i < vp.BROADCAST_ID]
        if bad:
            self.link.close()
            raise ValueError(f"VESC controller ids {bad} are not in 0..254")
        if pole_pairs < 1:
            self.link.close()
            raise ValueError(f"pole_pairs {pole_pairs} must be >= 1")
        self.pole_pairs = pole_pairs
        self._tacho = dict.fromkeys(self.params.esc_ids, 0.0)
        self._last_publish: float | None = None
        self._sent_errors = dict.fromkeys(self.params.esc_ids, 0)

    def _service(self, deadline: float) -> None:
        msg = self.link.recv(max(0.0, deadline - time.monotonic()))
        handled = 0
        while msg is not None and handled < RX_BUDGET:
            self._on_frame(msg)
            handled += 1
            msg = self.link.recv(0.0) if handled < RX_BUDGET else None

    def _on_frame(self, msg: can.Message) -> None:
        try:
            packet = vp.decode(msg)
        except vp.VescFrameError as exc:
            self.health.error(exc.kind, f"{self.name}: {exc}")
            return
        if isinstance(packet, vp.SetRpm):
            self._command(packet.controller_id, packet.erpm / self.pole_pairs)
        else:
            self.health.count("ignored")  # statuses (ours echoed, other VESCs) and other commands

    def _publish(self, states: dict[int, MotorState], errors: dict[int, int]) -> None:
        now = time.monotonic()
        dt = 0.0 if self._last_publish is None else now - self._last_publish
        self._last_publish = now
        for esc_id, state in states.items():
            erpm = state.rpm * self.pole_pairs
            self._tacho[esc_id] += erpm / 60.0 * dt * TACHO_STEPS_PER_EREV
            self._sent_errors[esc_id] = min(self._sent_errors[esc_id], errors[esc_id])  # restart
            if errors[esc_id] > self._sent_errors[esc_id]:
                self._sent_errors[esc_id] += 1
                good = vp.encode_status_1(esc_id, erpm, state.current_motor, state.duty)
                self.link.send(
                    can.Message(
                        arbitration_id=good.arbitration_id,
                        is_extended_id=True,
                        data=bytes(good.data[:7]),
                    )
                )
            else:
                self.link.send(vp.encode_status_1(esc_id, erpm, state.current_motor, state.duty))
            self.link.send(
                vp.encode_status_4(
                    esc_id, state.temperature_c, state.temperature_c, state.current_in, 0.0
                )
            )
            self.link.send(
                vp.encode_status_5(esc_id, _wrap_int32(self._tacho[esc_id]), state.voltage)
            )


def _wrap_int32(value: float) -> int:
    """The tachometer as the firmware's int32 counter holds it (wrapping on overflow)."""
    wrapped = int(value) % 2**32
    return wrapped - 2**32 if wrapped >= 2**31 else wrapped
