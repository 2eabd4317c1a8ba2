"""The faults to inject into the emulated gantry: the firmware's, which act in the machine
(machine.py), and the link's, which act in the transport (pty.py)."""

from __future__ import annotations

import dataclasses

from sagabot.hal.gantry.protocol import ALARMS, ERRORS


@dataclasses.dataclass
class Faults:
    """Faults to inject; change the fields of ``emulator.faults`` at any time.

    The firmware's own (``error``, ``alarm``, ``deaf_on_repeated_cancel``) act in the machine, on
    its clock; those of the link (``drop``, ``garble``, ``latency``, ``vanish_after``) in the
    transport (hal/emulator/pty.py), on the wall clock. "Into the run" counts from the first jog
    the machine accepts.
    """

    drop: float = 0.0
    """Probability that a byte on the link (either way) is lost."""
    garble: float = 0.0
    """Probability that a byte the device sends is replaced by another."""
    latency: float = 0.0
    """Seconds added before everything the device sends."""
    error: int | None = None
    """Answer lines with error:N instead of executing them, from line ``error_after`` on."""
    error_after: int = 0
    alarm: int | None = None
    """Raise ALARM:N once, ``alarm_after`` seconds into the run."""
    alarm_after: float = 0.0
    vanish_after: float | None = None
    """The port disappears this many seconds into the run."""
    deaf_on_repeated_cancel: bool = True
    """A jog cancel (0x85) that arrives while one is still decelerating leaves the device deaf,
    as GRBL 1.1h is (protocol.c: the suspend left at HOLD_COMPLETE | MOTION_CANCEL; grbl-sim fed
    two cancels about 90 ms apart went deaf in most stops): once stopped it reports Idle and
    answers ``?`` but parses no line until a cycle start (``~``), after which a line that was
    waiting runs, or a soft reset, which loses it. On by default, as on the firmware."""

    def check(self) -> None:
        """ValueError naming the first fault setting that makes no sense."""
        for key in ("drop", "garble"):
            value = getattr(self, key)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"fault {key} is a probability in [0, 1], got {value}")
        for key in ("latency", "alarm_after", "error_after"):
            if getattr(self, key) < 0:
                raise ValueError(f"fault {key} must be >= 0, got {getattr(self, key)}")
        if self.vanish_after is not None and self.vanish_after < 0:
            raise ValueError(f"fault vanish_after must be >= 0 seconds, got {self.vanish_after}")
        for key, known in (("error", ERRORS), ("alarm", ALARMS)):
            code = getattr(self, key)
            if code is not None and code not in known:
                raise ValueError(
                    f"fault {key} must be a GRBL {key} code ({min(known)} to {max(known)}), "
                    f"got {code}"
                )
        if self.alarm is None and self.alarm_after:
            raise ValueError("fault alarm_after needs alarm (the ALARM:N code to raise)")
        if self.error is None and self.error_after:
            raise ValueError("fault error_after needs error (the error:N code to answer)")
