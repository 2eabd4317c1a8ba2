"""Bringing a GRBL device up over its link: the soft reset that tells its state, the axes it
reports, the Alarm found at connect (left only as ``serial.on_alarm_at_start`` says), and what
``$$`` and ``$I`` tell (its settings, its planner and RX buffer, on grblHAL its axes)."""

from __future__ import annotations

import logging

from sagabot.hal.api import HalFault
from sagabot.hal.gantry import protocol, requirements
from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.link import GrblLink

log = logging.getLogger(__name__)

#: Seconds a homing cycle at connect may take.
HOMING_TIMEOUT = 60.0
#: Alarms after which the machine's position is lost: only homing makes it trustworthy again.
POSITION_LOST_ALARMS = frozenset({1, 3, 6, 7, 8, 9, 10, 11})


def bring_up(link: GrblLink, config: GantryConfig) -> int:
    """Reset the device to learn its state, check its axes, leave an Alarm only as configured,
    read its settings; where the pan is among a status report's positions. HalFault or
    HalTimeout, saying what to do, where it cannot be driven as configured."""
    status = _start(link)
    requirements.check_axes(link.axes, config, link.port)
    if status.state == "Alarm":
        _leave_start_alarm(link)
    _read_settings(link)
    return requirements.pan_index(link.build, config, link.port)


def _start(link: GrblLink) -> protocol.Status:
    """Soft-reset the device to learn its state; its first status report."""
    s = link.settings
    link.write(protocol.SOFT_RESET)
    link.wait(
        lambda: link.banners > 0,
        s.banner_timeout,
        f"no GRBL banner from {link.port} within {s.banner_timeout:g} s of a soft reset: is a "
        f"GRBL device at {s.baud} baud on this port?",
    )
    # Let the reset's output (ALARM:3, messages, a banner that crossed our reset) settle.
    link.settle()
    link.void_lines()
    status = link.poll()
    if status.mpos is None:
        raise HalFault(
            "the device reports work positions (WPos) without a work offset: set $10=1 so that "
            "its status reports give machine positions (MPos)"
        )
    link.axes = len(status.mpos)
    return status


def _leave_start_alarm(link: GrblLink) -> None:
    """Out of the Alarm state found at connect, only as ``on_alarm_at_start`` says: a lost
    position or a lock of unknown cause needs homing; "unlock" unlocks only the latter, with a
    warning."""
    action, alarms = link.settings.on_alarm_at_start, link.alarms
    seen = ", ".join(f"ALARM:{c} ({protocol.alarm_meaning(c)})" for c in alarms) or (
        "no ALARM line since we connected: locked at power-up with homing enabled, or by an "
        "alarm before a reset (GRBL does not repeat an alarm's cause after a reset: an ALARM:3 "
        "of an earlier session loses the position too)"
    )
    lost = POSITION_LOST_ALARMS.intersection(alarms)
    if action == "refuse" or (action == "unlock" and lost):
        if lost:
            why = "its position is lost, so it must be homed"
        else:
            why = "its position is unknown, so it needs homing; nothing is unlocked"
        raise HalFault(
            f"the gantry on {link.port} is in Alarm at connect: {seen}; {why} unless "
            "configured. Check the machine, then home ($H) it yourself, or set "
            'serial.on_alarm_at_start = "home" in the gantry config (sagabot transfer '
            "--on-alarm home)"
            + ("." if lost else '; "unlock" ($X, --on-alarm unlock) if you know where it is.')
        )
    log.warning("gantry in Alarm at connect (%s): %s as configured", seen, action)
    if action == "unlock" and not alarms:
        log.warning(
            "gantry: unlocking a lock of unknown cause: the machine position is unknown, and the "
            "soft limits are only as good as where the head really is; home it if unsure"
        )
    if action == "home":
        link.send(b"$H\n")
        try:
            link.wait_answered(timeout=HOMING_TIMEOUT)
        except BaseException:
            link.write(protocol.SOFT_RESET)  # a feed hold does not stop a homing cycle
            raise
    else:
        link.send(b"$X\n")
        link.wait_answered(timeout=link.settings.answer_timeout)
    if link.poll().state == "Alarm":
        codes = ", ".join(f"ALARM:{c}" for c in alarms) or "no alarm code"
        raise HalFault(f"the gantry stayed in Alarm after {action} ({codes} seen)")


def _read_settings(link: GrblLink) -> None:
    """``$$`` and ``$I``: the device's settings, and its RX buffer, planner and axes, which
    character counting then uses."""
    timeout = link.settings.answer_timeout
    link.send(b"$$\n")
    link.wait_answered(timeout=timeout)
    link.messages()
    link.send(b"$I\n")
    link.wait_answered(timeout=timeout)
    try:
        link.build = protocol.parse_build_info(link.messages())
    except ValueError as error:
        raise HalFault(f"the gantry on {link.port}: {error}") from error
    rx = link.build.rx_buffer
    if rx is not None and rx != link.settings.rx_buffer:
        log.info(
            f"gantry: the device's RX buffer is {rx} bytes ($I), not serial.rx_buffer = "
            f"{link.settings.rx_buffer}: using the device's"
        )
    if rx is not None:
        link.use_rx_buffer(rx)
