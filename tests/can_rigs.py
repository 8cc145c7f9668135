"""What the CAN driver tests share: waiting on the virtual bus, and the fixture that builds rigs
(a driver beside its emulated devices) on a manual clock by default and closes every one after the test."""

import threading
import time

import pytest

from hamletd.core.clock import ManualClock


def wait_for(predicate, timeout_s=2.0):
    end = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < end, "timed out waiting for the bus"
        time.sleep(0.0005)


class BusWatch:
    """Counts, rather than times, the traffic between a driver's channel and its emulator host on one
    virtual bus, so that a tick reads exactly the answers of its own time however loaded the machine:
    `wait()` returns once the host has handled every frame the channel sent (answers, and the periodic
    frames then due, sent) and the channel has handled every frame the host sent."""

    def __init__(self, channel, host, quiet_s=0.05):
        # Frames the host sent before the channel opened never reach it. Counted once, on a quiet bus:
        # nothing moves the manual clock meanwhile, so the host only answers, and it has answered all.
        last, since = None, time.monotonic()
        while True:
            counts = (channel.stats.tx_frames, host.frames_heard, host.frames_sent, channel.stats.rx_frames)
            if counts != last:
                last, since = counts, time.monotonic()
            elif time.monotonic() - since >= quiet_s and host.frames_heard >= channel.stats.tx_frames:
                break
            time.sleep(0.001)
        self.channel, self.host = channel, host
        self.lost = host.frames_sent - channel.stats.rx_frames

    def settled(self):
        # Left to right: once the host has heard everything, its frames_sent includes every answer.
        return self.host.frames_heard >= self.channel.stats.tx_frames and self.channel.stats.rx_frames + self.lost >= self.host.frames_sent

    def wait(self):
        wait_for(self.settled)


def configure_on_manual_clock(clock, devices, step_ns):
    """configure() each device while the manual clock moves on by ``step_ns`` every 2 ms of wall
    time: configure waits for replies and heartbeats, which the emulators send as time passes."""
    done, errors = threading.Event(), []

    def run():
        try:
            for device in devices:
                device.configure()
        except BaseException as exc:
            errors.append(exc)
        done.set()

    threading.Thread(target=run, daemon=True).start()
    while not done.wait(0.002):
        clock.advance(step_ns)
    if errors:
        raise errors[0]


def rig_fixture(rig_class):
    """A `rig` fixture for `rig_class(clock, **kwargs)`, which has a close()."""

    @pytest.fixture
    def rig():
        rigs = []

        def make(clock=None, **kwargs):
            r = rig_class(clock or ManualClock(1_000_000_000), **kwargs)
            rigs.append(r)
            return r

        yield make
        for r in rigs:
            r.close()

    return rig
