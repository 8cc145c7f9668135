"""One CAN bus shared by every driver on it: python-can underneath, frames routed by arbitration id.

A ``can.Notifier`` thread receives; each frame is stamped with the daemon clock on arrival and
handed to the handlers subscribed to its arbitration id, which update their device's state cache.
So a driver's ``read()`` only copies a cache and never waits on the bus. A thread rather than the
Notifier's event-loop mode because devices are configured (waiting for replies) before the loop
runs, and on the loop frames would wait out the pacer's busy-wait tail before being stamped. Sending never blocks
either (``timeout=0``): a full transmit queue is a fault to report, not a reason to stall a loop.

Frames a handler cannot decode are refused and logged (first per id, then counted), error frames
are decoded (bus-off is a fault until the controller restarts; error-warning and error-passive are
``bus_state`` and one warning per change, not faults: the controller still sends and receives, and
if frames stop getting through the drivers' own timeouts stop the robot), and a receive error keeps
the bus marked faulty until frames arrive again. The arm and the chassis may share one channel; it opens on
the first ``open()`` and closes on the last ``close()``.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable, Iterable, Mapping

import can

from drivers.can_error_frames import BUS_OFF_STATE, ERROR_ACTIVE, decode_error_frame
from hamletd.core.clock import Clock
from hamletd.core.errors import HardwareError

if TYPE_CHECKING:
    from hamletd.config.drivers import DriversConfig

log = logging.getLogger(__name__)

FrameHandler = Callable[[bytes, int], None]  # (data, receive time in clock ns)
# How often the receive thread re-checks for shutdown, and how long it backs off after an error.
_RX_POLL_S = 0.05
_RX_ERROR_BACKOFF_S = 0.1
_WAIT_SLICE_S = 0.002


@dataclass
class ChannelStats:
    rx_frames: int = 0
    tx_frames: int = 0
    tx_errors: int = 0
    bad_frames: int = 0
    error_frames: int = 0
    unrouted_frames: int = 0


class CanChannel:
    def __init__(
        self,
        interface: str,
        channel: str,
        clock: Clock,
        bitrate: int | None = None,
        options: Mapping[str, object] | None = None,
    ) -> None:
        self.interface = interface
        self.channel = channel
        self.name = f"{interface} {channel}"
        self.clock = clock
        self.stats = ChannelStats()
        self._bitrate = bitrate
        self._options = dict(options or {})
        self._handlers: dict[int, tuple[FrameHandler, ...]] = {}
        self._arrived = threading.Condition()
        self._users = 0
        self._bus: can.BusABC | None = None
        self._notifier: can.Notifier | None = None
        self._closing = threading.Event()
        self._bus_off = False
        self.bus_state = ERROR_ACTIVE  # the controller's state from its error frames
        self._rx_error: str | None = None
        self._tx_error: str | None = None
        self._logged_bad_ids: set[int] = set()
        self._logged_bus_errors: set[str] = set()

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        """Open the bus for one more user (the first opens it); HardwareError in one line."""
        with self._arrived:
            self._users += 1
            if self._users > 1:
                return
            kwargs = dict(self._options)
            if self._bitrate is not None:
                kwargs.setdefault("bitrate", self._bitrate)
            try:
                self._bus = can.Bus(interface=self.interface, channel=self.channel, **kwargs)
            except Exception as exc:  # python-can raises many kinds (OSError, CanError, ImportError)
                self._users -= 1
                raise HardwareError(f"CAN {self.name}: cannot open the bus: {exc}") from None
            self._closing.clear()
            self._bus_off, self._rx_error, self._tx_error = False, None, None
            self.bus_state = ERROR_ACTIVE
            self._notifier = can.Notifier(self._bus, [_Router(self)], timeout=_RX_POLL_S)

    def close(self) -> None:
        """Release one user; the last one stops the receive thread and shuts the bus down."""
        with self._arrived:
            if self._users == 0:
                return
            self._users -= 1
            if self._users > 0:
                return
            notifier, bus = self._notifier, self._bus
            self._notifier = self._bus = None
        self._closing.set()
        if notifier is not None:
            notifier.stop(timeout=1.0)
        if bus is not None:
            bus.shutdown()

    @property
    def is_open(self) -> bool:
        return self._bus is not None

    # ------------------------------------------------------------------ routing
    def subscribe(self, arbitration_id: int, handler: FrameHandler) -> None:
        with self._arrived:
            self._handlers[arbitration_id] = self._handlers.get(arbitration_id, ()) + (handler,)

    def unsubscribe(self, handler: FrameHandler) -> None:
        with self._arrived:
            self._handlers = {
                aid: kept for aid, hs in self._handlers.items() if (kept := tuple(h for h in hs if h != handler))
            }

    def release(self, handlers: Iterable[FrameHandler]) -> None:
        """What a device does when done with the channel: drop its handlers, then close for it."""
        for handler in handlers:
            self.unsubscribe(handler)
        self.close()

    def wait_until(self, predicate: Callable[[], bool], deadline_ns: int) -> bool:
        """Block (bring-up only, never in a loop) until ``predicate()`` or the clock passes the deadline."""
        with self._arrived:
            while not predicate():
                if self.clock.now_ns() >= deadline_ns:
                    return predicate()
                self._arrived.wait(_WAIT_SLICE_S)
        return True

    # ------------------------------------------------------------------ sending
    def send(self, arbitration_id: int, data: bytes = b"", remote: bool = False) -> bool:
        """Queue one standard-id frame without waiting; False (and a fault) if it could not be."""
        bus = self._bus
        if bus is None:
            return False
        msg = can.Message(
            arbitration_id=arbitration_id,
            data=data,
            is_extended_id=False,
            is_remote_frame=remote,
            dlc=8 if remote else len(data),
        )
        try:
            bus.send(msg, timeout=0)
        except (can.CanError, OSError) as exc:
            self.stats.tx_errors += 1
            text = f"send failed: {exc}"
            if text != self._tx_error:
                log.error("CAN %s: %s", self.name, text)
            self._tx_error = text
            return False
        self.stats.tx_frames += 1
        self._tx_error = None
        return True

    # ------------------------------------------------------------------ health
    @property
    def fault(self) -> str | None:
        """The bus's current problem, or None: bus-off, receive or transmit failure."""
        if self._bus_off:
            return f"CAN {self.name}: bus-off"
        if self._rx_error is not None:
            return f"CAN {self.name}: {self._rx_error}"
        if self._tx_error is not None:
            return f"CAN {self.name}: {self._tx_error}"
        return None

    # ------------------------------------------------------------------ receive thread side
    def _on_frame(self, msg: can.Message) -> None:
        t_ns = self.clock.now_ns()
        self._rx_error = None
        if msg.is_error_frame:
            self._on_error_frame(msg)
            return
        try:
            self._dispatch(msg, t_ns)
        finally:
            # Counted once the handlers have run: whoever waits on the count sees their effect.
            self.stats.rx_frames += 1
            with self._arrived:
                self._arrived.notify_all()

    def _dispatch(self, msg: can.Message, t_ns: int) -> None:
        if msg.is_remote_frame or msg.is_extended_id:
            return  # requests (our own, looped back) and 29-bit traffic belong to no handler here
        handlers = self._handlers.get(msg.arbitration_id)
        if not handlers:
            self.stats.unrouted_frames += 1
            return
        data = bytes(msg.data)
        for handler in handlers:
            try:
                handler(data, t_ns)
            except ValueError as exc:
                self._refuse(msg.arbitration_id, data, str(exc))
            except Exception:  # a bug in one handler must not end reception for the others
                self.stats.bad_frames += 1
                log.exception("CAN %s: handler failed on id %#05x", self.name, msg.arbitration_id)

    def _refuse(self, arbitration_id: int, data: bytes, reason: str) -> None:
        self.stats.bad_frames += 1
        if arbitration_id not in self._logged_bad_ids:
            self._logged_bad_ids.add(arbitration_id)
            log.warning("CAN %s: refused frame id %#05x [%s]: %s (further ones from this id are counted)",
                        self.name, arbitration_id, data.hex(" "), reason)

    def _on_error_frame(self, msg: can.Message) -> None:
        error = decode_error_frame(msg.arbitration_id, bytes(msg.data))
        if error.restarted and self._bus_off:
            self._bus_off = False
            log.warning("CAN %s: controller restarted after bus-off", self.name)
        if error.bus_off:
            if not self._bus_off:
                log.error("CAN %s: bus-off (%s)", self.name, error.description)
            self._bus_off = True
        if error.state is not None and error.state != self.bus_state:
            if error.state != BUS_OFF_STATE:
                log.warning("CAN %s: controller %s -> %s (%s)", self.name, self.bus_state, error.state, error.description)
            self.bus_state = error.state
        elif not error.bus_off and error.description not in self._logged_bus_errors:
            self._logged_bus_errors.add(error.description)
            log.warning("CAN %s: error frame: %s (further ones are counted)", self.name, error.description)
        # Counted only once the fault state is updated: whoever sees the count sees the state.
        self.stats.error_frames += 1
        with self._arrived:
            self._arrived.notify_all()

    def _on_receive_error(self, exc: Exception) -> None:
        text = f"receive failed: {exc}"
        if text != self._rx_error:
            log.error("CAN %s: %s", self.name, text)
        self._rx_error = text
        # The Notifier retries at once; a broken interface would otherwise spin this thread.
        self._closing.wait(_RX_ERROR_BACKOFF_S)


class _Router(can.Listener):
    """The Notifier's listener: everything goes back to the channel."""

    def __init__(self, channel: CanChannel) -> None:
        self._channel = channel

    def on_message_received(self, msg: can.Message) -> None:
        self._channel._on_frame(msg)

    def on_error(self, exc: Exception) -> None:
        self._channel._on_receive_error(exc)

    def stop(self) -> None:
        """Nothing buffered to flush."""


def channels_for(config: "DriversConfig", clock: Clock) -> tuple[CanChannel, CanChannel]:
    """The arm's and the chassis's channel: one shared object when both name the same bus."""
    arm = CanChannel(config.interface, config.arm_channel, clock, config.bitrate, config.bus_options)
    if config.chassis_channel == config.arm_channel:
        return arm, arm
    return arm, CanChannel(config.interface, config.chassis_channel, clock, config.bitrate, config.bus_options)
