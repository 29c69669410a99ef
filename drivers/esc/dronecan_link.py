"""A ``dronecan`` CAN driver that runs over a supervised :class:`CanLink`.

dronecan's own python-can driver opens its bus itself (so the link cannot reopen
it), calls ``flush_tx_buffer`` after each send (the ``virtual`` and
``udp_multicast`` buses do not implement it), turns ``receive(timeout)`` seconds
into milliseconds (``spin(t)`` then blocks ~1000x longer than asked), marks every
frame extended and drops error frames silently. This adapter keeps dronecan's
transfer layer and node, and gives the frames to it only after counting what a
DroneCAN node must ignore: standard-id frames, remote frames, frames without a
tail byte. The node is spun with ``spin(0)`` from one I/O thread; ``wait`` does the
blocking part with a timeout in seconds.

:class:`CountingTransferManager` replaces the node's multi-frame reassembly, which
drops frames unseen and never forgets an unfinished transfer.
"""

from __future__ import annotations

import time
from typing import Any

import can
from dronecan.driver.common import AbstractDriver, CANFrame
from dronecan.transport import TransferManager

from drivers.esc.can_link import CanLink
from hal.interfaces import DeviceHealth

#: Frames handed to the node per ``spin(0)``, so a flood cannot starve the command tick.
DEFAULT_RX_BUDGET = 64
#: An unfinished multi-frame transfer is dropped after this long without a frame
#: (dronecan's own ``remove_inactive_transfers`` default; an esc.Status takes < 1 ms).
TRANSFER_TIMEOUT_S = 1.0
#: Most transfers reassembled at once; an ESC bus has a few (one per node and type).
MAX_ACTIVE_TRANSFERS = 64


class CountingTransferManager(TransferManager):
    """dronecan's multi-frame reassembly with what it drops counted and its memory bounded.

    dronecan ignores a frame that continues no transfer without a word, silently
    restarts a transfer on a second start frame, and never expires an unfinished one
    (nothing calls ``remove_inactive_transfers``, which would fail anyway: it deletes
    from the dict it iterates), so junk start frames on the bus grow it for ever.
    Counters: ``orphan_frame`` (continues no transfer), ``incomplete_transfer``
    (restarted, timed out or evicted before its last frame).
    """

    def __init__(
        self,
        health: DeviceHealth,
        *,
        timeout_s: float = TRANSFER_TIMEOUT_S,
        limit: int = MAX_ACTIVE_TRANSFERS,
    ) -> None:
        super().__init__()
        self.health = health
        self.timeout_s = timeout_s
        self.limit = limit
        self._next_expiry = 0.0

    @classmethod
    def install(cls, node: Any, health: DeviceHealth) -> CountingTransferManager:
        """Put a counting manager into a dronecan ``Node`` (it offers no hook for this)."""
        if not isinstance(getattr(node, "_transfer_manager", None), TransferManager):
            raise RuntimeError("this dronecan version keeps no Node._transfer_manager to replace")
        manager = cls(health)
        node._transfer_manager = manager
        return manager

    def receive_frame(self, frame: Any) -> list[Any] | None:
        """dronecan's ``receive_frame``: the frames of a finished transfer, else None."""
        now = time.monotonic()  # the clock dronecan stamps active transfers with
        if now >= self._next_expiry:
            self._expire(now - self.timeout_s)
            self._next_expiry = now + self.timeout_s / 4
        key = frame.transfer_key
        open_already = key in self.active_transfers
        if not open_already and not frame.start_of_transfer:
            self.health.reject("orphan_frame")
            return None
        if frame.start_of_transfer:
            if open_already:
                self._drop(key, "restarted before its last frame")
            elif not frame.end_of_transfer and len(self.active_transfers) >= self.limit:
                stamps = self.active_transfer_timestamps
                self._drop(min(stamps, key=stamps.__getitem__), f"{self.limit} transfers open")
        return super().receive_frame(frame)

    def _expire(self, before: float) -> None:
        stale = [k for k, t in self.active_transfer_timestamps.items() if t < before]
        for key in stale:
            self._drop(key, f"no frame for {self.timeout_s} s")

    def _drop(self, key: tuple[int, int], why: str) -> None:
        self.active_transfers.pop(key, None)
        self.active_transfer_timestamps.pop(key, None)
        self.health.error(
            "incomplete_transfer", f"DroneCAN transfer {key[0]:#010x}/{key[1]} dropped: {why}"
        )


class LinkDriver(AbstractDriver):
    """dronecan ``AbstractDriver`` over a :class:`CanLink`, with a per-spin frame budget."""

    def __init__(self, link: CanLink, health: DeviceHealth) -> None:
        super().__init__()
        self.link = link
        self.health = health
        self._pending: CANFrame | None = None
        self._budget = DEFAULT_RX_BUDGET

    def begin_spin(self, budget: int = DEFAULT_RX_BUDGET) -> None:
        """Allow ``budget`` more frames to reach the node before ``receive`` says none."""
        self._budget = budget

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` s for one usable frame and keep it for the next spin."""
        if self._pending is not None:
            return True
        deadline = time.monotonic() + max(timeout, 0.0)
        while True:
            msg = self.link.recv(max(0.0, deadline - time.monotonic()))
            if msg is None:
                return False
            frame = self._accept(msg)
            if frame is not None:
                self._pending = frame
                return True
            if time.monotonic() >= deadline:
                return False

    def receive(self, timeout: float | None = None) -> CANFrame | None:
        """Next usable frame for the node; ``timeout`` in seconds (0: do not block)."""
        if self._budget <= 0:
            return None
        frame, self._pending = self._pending, None
        if frame is None:
            limit = 0.0 if timeout is None else max(timeout, 0.0)
            deadline = time.monotonic() + limit
            while frame is None:
                msg = self.link.recv(max(0.0, deadline - time.monotonic()))
                if msg is None:
                    return None
                frame = self._accept(msg)
        self._budget -= 1
        self._rx_hook(frame)
        return frame

    def send_frame(self, frame: CANFrame) -> None:
        """Transmit one dronecan frame; a bus that is down is counted by the link."""
        if frame.canfd or len(frame.data) > 8:
            self.health.error("tx_rejected", f"CAN FD frame of {len(frame.data)} bytes not sent")
            return
        msg = can.Message(
            arbitration_id=frame.id,
            is_extended_id=frame.extended,
            data=bytes(frame.data),
        )
        if self.link.send(msg):
            self._tx_hook(frame)

    def close(self) -> None:
        self.link.close()

    def _accept(self, msg: can.Message) -> CANFrame | None:
        """A frame dronecan can parse, or None with the reason counted."""
        if not msg.is_extended_id:
            self.health.reject("foreign_frame")  # DroneCAN uses 29-bit ids only
            return None
        if msg.is_remote_frame:
            self.health.error("bad_frame", f"remote frame id {msg.arbitration_id:#x}")
            return None
        if msg.is_fd or not 1 <= len(msg.data) <= 8:
            self.health.error(
                "bad_frame",
                f"frame id {msg.arbitration_id:#x} with {len(msg.data)} data bytes "
                "(DroneCAN needs 1..8 with the tail byte last)",
            )
            return None
        return CANFrame(
            msg.arbitration_id, bytearray(msg.data), True, ts_monotonic=time.monotonic()
        )
