"""Runs emulated devices on one python-can bus: frames in by arbitration id, replies and cyclic frames out.

The host's thread stands in for the devices' firmware: it waits on the bus (``recv`` with a short
timeout, the emulated hardware's own time), answers at once, and advances every device to the
injected clock's "now" between frames, so with a manual clock the devices only move when the
clock's owner advances it.
"""

from __future__ import annotations

import logging
import threading
from typing import Protocol, Sequence

import can

from hamletd.core.clock import Clock

log = logging.getLogger(__name__)

_RECV_S = 0.001


class EmulatedDevice(Protocol):
    @property
    def arbitration_ids(self) -> tuple[int, ...]: ...

    def on_frame(self, arbitration_id: int, data: bytes, remote: bool, t_ns: int) -> list[tuple[int, bytes]]: ...

    def periodic(self, t_ns: int) -> list[tuple[int, bytes]]: ...

    def advance(self, t_ns: int) -> None: ...


class EmulatorHost:
    def __init__(self, bus: can.BusABC, devices: Sequence[EmulatedDevice], clock: Clock) -> None:
        self.bus = bus
        self.devices = list(devices)
        self.clock = clock
        self._routes: dict[int, EmulatedDevice] = {}
        for device in self.devices:
            for aid in device.arbitration_ids:
                if aid in self._routes:
                    raise ValueError(f"two emulated devices answer on arbitration id {aid:#05x}")
                self._routes[aid] = device
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames_sent = 0
        self.frames_heard = 0  # counted after the answer and the periodic frames then due are sent

    def start(self) -> "EmulatorHost":
        self.step(self.clock.now_ns())
        self._thread = threading.Thread(target=self._run, name=f"emulators on {self.bus.channel_info}", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread and shut the bus down; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.bus.shutdown()

    def __enter__(self) -> "EmulatorHost":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send_error_frame(self, error_class: int, data: bytes = bytes(8)) -> None:
        """Put a SocketCAN-style error frame on the bus (bus-off, error passive ...)."""
        self.bus.send(can.Message(arbitration_id=error_class, data=data, is_error_frame=True, is_extended_id=False))

    def handle(self, msg: can.Message) -> None:
        if msg.is_error_frame or msg.is_extended_id:
            return
        device = self._routes.get(msg.arbitration_id)
        if device is None:
            return
        self._send(device.on_frame(msg.arbitration_id, bytes(msg.data), msg.is_remote_frame, self.clock.now_ns()))

    def step(self, t_ns: int) -> None:
        for device in self.devices:
            self._send(device.periodic(t_ns))

    def _send(self, frames: list[tuple[int, bytes]]) -> None:
        for aid, data in frames:
            try:
                self.bus.send(can.Message(arbitration_id=aid, data=data, is_extended_id=False))
                self.frames_sent += 1
            except can.CanError as exc:
                log.warning("emulators: could not send %#05x: %s", aid, exc)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                msg = self.bus.recv(timeout=_RECV_S)
            except can.CanError as exc:
                log.error("emulators: bus receive failed: %s", exc)
                return
            if msg is not None:
                self.handle(msg)
            self.step(self.clock.now_ns())
            if msg is not None:
                self.frames_heard += 1
