"""What a gantry session counts, as one value: the figures ``sagabot transfer`` prints and writes
to transfer.json, and every stop the session made with its times."""

from __future__ import annotations

import dataclasses
import statistics


@dataclasses.dataclass(frozen=True)
class StopRecord:
    """One stop of the head: why, and when each part of it happened (time.monotonic()).

    Attributes:
      reason: "watchdog" (no new step in time), "fault" (an error, an alarm, an exception in a
        call), or "stop" (close(), a reset move, a step after an interruption).
      last_sent: when the last line before the stop went out (None: none since connect).
      cancel: when the jog cancel (or, for a cycle, the feed hold) went out.
      rest: when the first status report received after every line was answered showed the head
        at rest (None: not seen, as after a soft reset or a lost link).
      lines_after: lines answered after the cancel: jog lines that were in the device's RX buffer
        and ran after it (gnea/grbl#95).
    """

    reason: str
    last_sent: float | None
    cancel: float
    rest: float | None = None
    lines_after: int = 0

    @property
    def cancel_after(self) -> float | None:
        """Seconds from the last line sent to the cancel."""
        return None if self.last_sent is None else self.cancel - self.last_sent

    @property
    def rest_after(self) -> float | None:
        """Seconds from the last line sent to the head at rest."""
        if self.last_sent is None or self.rest is None:
            return None
        return self.rest - self.last_sent


@dataclasses.dataclass(frozen=True)
class GantryStats:
    """A gantry session's counts since connect.

    Attributes:
      overruns: control timesteps that ran late.
      watchdog_trips: times the watchdog stopped the head (no new step in time).
      refused_jogs: jogs the device refused with error:8 (it ran the one before as a cycle).
      lead_polls, dry_polls: status polls just before a moving timestep's end, and those that
        found the head stopped (the planner had run dry between timesteps).
      skipped_reports, skipped_lines: status reports and other lines that could not be read
        (line noise) and were skipped.
      lost_answers: lines taken as answered because their answers could not be read (the
        device at rest, every line parsed, unreadable lines where the answers would be).
      deaf_recoveries: times the device had stopped taking lines after a jog cancel and a cycle
        start (``~``) woke it without a reset.
      pose_lag: how far (arena units) the measured position was from the commanded one at each
        read: mean, max and the reads counted (None before the first).
      stops: every stop, oldest first.
    """

    overruns: int = 0
    watchdog_trips: int = 0
    refused_jogs: int = 0
    lead_polls: int = 0
    dry_polls: int = 0
    skipped_reports: int = 0
    skipped_lines: int = 0
    lost_answers: int = 0
    deaf_recoveries: int = 0
    pose_lag: dict[str, float] | None = None
    stops: tuple[StopRecord, ...] = ()

    def stop_summary(self) -> dict[str, object]:
        """The stops in figures: how many, and the median and max seconds from the last sends
        to the cancel and to the head at rest, and the lines that ran after a cancel."""
        summary: dict[str, object] = {"count": len(self.stops)}
        for key in ("cancel_after", "rest_after"):
            values = [v for s in self.stops if (v := getattr(s, key)) is not None]
            if values:
                summary[key] = {"median": statistics.median(values), "max": max(values)}
        summary["lines_after_cancel"] = sum(s.lines_after for s in self.stops)
        summary["not_seen_at_rest"] = sum(1 for s in self.stops if s.rest is None)
        return summary

    def to_dict(self) -> dict[str, object]:
        """Plain data for transfer.json: the counts, the pose lag and the stop summary."""
        data = {
            field.name: getattr(self, field.name)
            for field in dataclasses.fields(self)
            if field.name != "stops"
        }
        data["stops"] = self.stop_summary()
        return data
