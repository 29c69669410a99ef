"""Fault injection on a CAN bus: a python-can bus wrapper that fails on purpose.

A :class:`FaultPlan` is shared by every bus a :func:`faulty_opener` opens, so a
fault armed once survives the driver closing and reopening its bus, as a real
fault would. The wrapper raises exactly what python-can raises for a failing
device (``CanOperationError`` on send/receive, ``CanInitializationError`` on
open) and can hand the receiver a bus-off error frame.
"""

from __future__ import annotations

import random
import threading
from typing import Any

import can

from drivers.esc.can_link import CAN_ERR_BUSOFF, BusOpener


class FaultPlan:
    """Faults to inject next; each counter is consumed as the faults happen."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.fail_sends = 0
        self.fail_recvs = 0
        self.fail_opens = 0
        self.bus_off_frames = 0
        self.opened = 0
        self.injected: dict[str, int] = {"send": 0, "recv": 0, "open": 0, "bus_off": 0}

    def arm(self, *, sends: int = 0, recvs: int = 0, opens: int = 0, bus_off: int = 0) -> FaultPlan:
        """Fail the next ``sends`` sends, ``recvs`` receives, ``opens`` opens, report bus-off."""
        with self._lock:
            self.fail_sends += sends
            self.fail_recvs += recvs
            self.fail_opens += opens
            self.bus_off_frames += bus_off
        return self

    def clear(self) -> FaultPlan:
        """Disarm every fault not yet injected (the fault is over; counts stay)."""
        with self._lock:
            self.fail_sends = self.fail_recvs = self.fail_opens = self.bus_off_frames = 0
        return self

    def take(self, what: str) -> bool:
        """Consume one armed fault of kind ``what`` (send, recv, open, bus_off)."""
        attr = {
            "send": "fail_sends",
            "recv": "fail_recvs",
            "open": "fail_opens",
            "bus_off": "bus_off_frames",
        }[what]
        with self._lock:
            if getattr(self, attr) <= 0:
                return False
            setattr(self, attr, getattr(self, attr) - 1)
            self.injected[what] += 1
            return True


class FaultyBus(can.BusABC):
    """Wraps a real python-can bus and fails when its :class:`FaultPlan` says so."""

    def __init__(self, inner: can.BusABC, plan: FaultPlan, **kwargs: Any) -> None:
        self.inner = inner
        self.plan = plan
        super().__init__(channel=getattr(inner, "channel_info", "faulty"), **kwargs)
        self.channel_info = f"faulty({getattr(inner, 'channel_info', '?')})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self.plan.take("send"):
            raise can.CanOperationError("injected send failure (ENOBUFS)")
        self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.plan.take("recv"):
            raise can.CanOperationError("injected receive failure (ENETDOWN)")
        if self.plan.take("bus_off"):
            return bus_off_frame(), True
        return self.inner.recv(timeout), True

    def shutdown(self) -> None:
        super().shutdown()
        self.inner.shutdown()


def faulty_opener(inner: BusOpener, plan: FaultPlan) -> BusOpener:
    """An opener whose buses fail per ``plan``, and whose opening fails while armed."""

    def open_bus() -> can.BusABC:
        if plan.take("open"):
            raise can.CanInitializationError("injected open failure (no such device)")
        bus = FaultyBus(inner(), plan)
        with plan._lock:
            plan.opened += 1
        return bus

    return open_bus


def bus_off_frame() -> can.Message:
    """The error frame SocketCAN delivers when the controller went bus-off."""
    return can.Message(
        arbitration_id=CAN_ERR_BUSOFF,
        is_error_frame=True,
        is_extended_id=False,
        dlc=8,
        data=bytes(8),
    )


class FrameLoss:
    """Drops a seeded fraction of the frames a :class:`LossyBus` sends and receives."""

    def __init__(self, seed: int = 0) -> None:
        self._lock = threading.Lock()
        self._rng = random.Random(seed)
        self.fraction = 0.0
        self.dropped = 0

    def set(self, fraction: float) -> None:
        if not 0.0 <= fraction <= 1.0:
            raise ValueError(f"drop fraction {fraction} is not in [0, 1]")
        with self._lock:
            self.fraction = fraction

    def drop(self) -> bool:
        with self._lock:
            if self.fraction <= 0.0 or self._rng.random() >= self.fraction:
                return False
            self.dropped += 1
            return True


class LossyBus(can.BusABC):
    """A bus on which a :class:`FrameLoss` fraction of frames silently vanishes."""

    def __init__(self, inner: can.BusABC, loss: FrameLoss, **kwargs: Any) -> None:
        self.inner = inner
        self.loss = loss
        super().__init__(channel=getattr(inner, "channel_info", "lossy"), **kwargs)
        self.channel_info = f"lossy({getattr(inner, 'channel_info', '?')})"

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self.loss.drop():
            self.inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg = self.inner.recv(timeout)
        if msg is not None and self.loss.drop():
            return None, True
        return msg, True

    def shutdown(self) -> None:
        super().shutdown()
        self.inner.shutdown()


def lossy_opener(inner: BusOpener, loss: FrameLoss) -> BusOpener:
    def open_bus() -> can.BusABC:
        return LossyBus(inner(), loss)

    return open_bus
