"""The motion watchdog's rule (hal/gantry/watchdog.py), on a clock the test moves by hand."""

import threading

import pytest

from sagabot.hal.gantry.watchdog import Watchdog


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _step(watchdog: Watchdog, clock: Clock, *, sending: float = 0.0, pacing: float = 0.1) -> None:
    """A step as the gantry makes one: its commands take ``sending`` s to go out, then it waits
    ``pacing`` s for the end of its timestep."""
    watchdog.begin()
    clock.now += sending
    watchdog.sent()
    clock.now += pacing
    watchdog.end()


def test_motion_is_stopped_once_when_no_command_follows_within_the_limit():
    clock, stops = Clock(), []
    watchdog = Watchdog(0.15, clock=clock)
    _step(watchdog, clock, pacing=0.0)
    clock.now += 0.15
    assert not watchdog.check(lambda: stops.append(clock.now))  # at the limit: not yet
    clock.now += 0.001
    assert watchdog.check(lambda: stops.append(clock.now))
    clock.now += 10.0
    assert not watchdog.check(lambda: stops.append(clock.now))  # once: it disarmed
    assert stops == [pytest.approx(0.151)]


def test_the_clock_counts_from_the_end_of_the_sends():
    clock = Clock()
    watchdog = Watchdog(0.15, clock=clock)
    _step(watchdog, clock, sending=0.5, pacing=0.1)  # a slow send, then the timestep's end
    clock.now += 0.049
    assert not watchdog.check(pytest.fail)  # 0.149 s after the sends
    clock.now += 0.002
    assert watchdog.check(lambda: None)


def test_steps_in_time_are_never_stopped():
    clock = Clock()
    watchdog = Watchdog(0.15, clock=clock)
    for _ in range(20):
        _step(watchdog, clock)
        clock.now += 0.04  # the controller's own time between steps
        assert not watchdog.check(pytest.fail)


def test_it_never_fires_inside_a_step_however_long_the_step_takes():
    """A step that waits for room in the device's buffer, or whose timestep is long, is still
    commanding; once it returns, the limit counts from its sends."""
    clock = Clock()
    watchdog = Watchdog(0.15, clock=clock)
    _step(watchdog, clock)
    watchdog.begin()
    clock.now += 30.0  # waiting for room
    assert not watchdog.check(pytest.fail)
    watchdog.sent()
    clock.now += 5.0  # a long pace
    assert not watchdog.check(pytest.fail)
    watchdog.end()
    assert watchdog.check(lambda: None)  # 5 s after the sends, and out of the step


def test_nothing_is_watched_before_the_first_command_or_after_a_stop():
    clock = Clock()
    watchdog = Watchdog(0.15, clock=clock)
    clock.now += 100.0
    assert not watchdog.check(pytest.fail)
    _step(watchdog, clock)
    watchdog.disarm()  # the motion was stopped (an error, a close)
    clock.now += 100.0
    assert not watchdog.check(pytest.fail)


def test_a_step_that_begins_during_a_stop_waits_for_the_stop():
    """The stop is made under the watchdog's lock: a step beginning meanwhile follows it, so
    the stop never cancels that step's motion."""
    clock = Clock()
    watchdog = Watchdog(0.15, clock=clock)
    _step(watchdog, clock)
    clock.now += 1.0
    stopping, release, order = threading.Event(), threading.Event(), []

    def stop():
        stopping.set()
        release.wait(10.0)
        order.append("stopped")

    checker = threading.Thread(target=watchdog.check, args=(stop,))
    checker.start()
    assert stopping.wait(10.0)
    stepper = threading.Thread(target=lambda: (watchdog.begin(), order.append("stepping")))
    stepper.start()
    stepper.join(0.2)
    assert stepper.is_alive()  # held until the stop is done
    release.set()
    checker.join(10.0)
    stepper.join(10.0)
    assert order == ["stopped", "stepping"]


@pytest.mark.parametrize("limit", [0, -1.0, float("nan"), float("inf"), "0.15", True])
def test_a_limit_that_is_not_a_positive_number_of_seconds_is_refused(limit):
    with pytest.raises(ValueError, match="watchdog limit"):
        Watchdog(limit)
