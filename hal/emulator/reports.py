"""What the emulated GRBL prints besides its answers, as report.c words it: the status report
(``StatusReport``), the banners, ``$`` (HELP), ``$I`` (``build_info``), ``$$``
(``settings_lines``) and the unlock message. ``axes="XYZA"`` presents as grblHAL (its
banner, ``$I``, and $103/$113/$123/$133 in ``$$``).
"""

from __future__ import annotations

from sagabot.hal.emulator.settings import AXIS_SETTINGS, FLOAT_SETTINGS, MachineSettings

BANNERS = {
    "XYZ": b"\r\nGrbl 1.1h ['$' for help]\r\n",
    "XYZA": b"\r\nGrblHAL 1.1f ['$' or '$HELP' for help]\r\n",
}
#: The build dates $I reports: the 1.1h release most boards run, and a grblHAL build.
GRBL_BUILD = "20190830"
GRBLHAL_BUILD = "20240222"
HELP = "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]"
UNLOCK_MESSAGE = "[MSG:'$H'|'$X' to unlock]"
_BUSY_STATES = frozenset({"Run", "Hold", "Jog"})


def build_info(settings: MachineSettings) -> list[str]:
    """The lines ``$I`` prints (report_build_info)."""
    s = settings
    if s.axes == "XYZ":
        return [f"[VER:1.1h.{GRBL_BUILD}:]", f"[OPT:V,{s.planner_blocks},{s.rx_buffer}]"]
    n = len(s.axes)
    return [
        f"[VER:1.1f.{GRBLHAL_BUILD}:]",
        f"[OPT:V,{s.planner_blocks},{s.rx_buffer},{n},0]",
        f"[AXS:{n}:{s.axes}]",
        "[FIRMWARE:grblHAL]",
    ]


def settings_lines(numbers: dict[int, float], settings: MachineSettings) -> list[str]:
    """The lines ``$$`` prints (report_grbl_settings): the global $-settings as stored
    (``numbers``, by number), then the per-axis ones from ``settings``."""
    lines = []
    for key, value in numbers.items():
        text = f"{value:.3f}" if key in FLOAT_SETTINGS else f"{value:.0f}"
        lines.append(f"${key}={text}")
    for base, field in AXIS_SETTINGS.items():
        values = getattr(settings, field)
        lines += [f"${base + i}={v:.3f}" for i, v in enumerate(values)]
    return lines


class StatusReport:
    """Status reports as 1.1h's report_realtime_status builds them, with the counters
    (sys.report_wco_counter, sys.report_ovr_counter) that put the WCO: and Ov: fields into the
    reports ``?`` gets every so often, as on the wire (more seldom while busy).

    Args:
      axes: the machine's axis letters (one zero of WCO: each).
    """

    def __init__(self, axes: str) -> None:
        self.axes = axes
        self.reset()

    def reset(self) -> None:
        """A reset's: the next report that refreshes carries WCO: and Ov:."""
        self._wco_count = self._ovr_count = 0

    def build(
        self,
        *,
        state: str,
        hold_complete: bool,
        mask: int,
        position: tuple[float, ...],
        planner_free: int,
        rx_free: int,
        speed: float,
        refresh: bool,
    ) -> str:
        """The report: ``state`` (Hold as Hold:0 once ``hold_complete``, else Hold:1), the
        ``position`` (units, whole steps) as MPos: or WPos: and the Bf: field by $10's ``mask``,
        the ``speed`` (units/s) as FS:. With ``refresh`` (a report ``?`` gets) the counters
        count, and WCO: and Ov: come when they run out."""
        shown = state
        if state == "Hold":
            shown = f"Hold:{0 if hold_complete else 1}"
        where = "MPos" if mask & 1 else "WPos"
        fields = [shown, f"{where}:" + ",".join(f"{v:.3f}" for v in position)]
        if mask & 2:
            fields.append(f"Bf:{planner_free},{rx_free}")
        fields.append(f"FS:{speed * 60.0:.0f},0")
        if refresh:
            busy = state in _BUSY_STATES
            if self._wco_count > 0:
                self._wco_count -= 1
            else:
                self._wco_count = 29 if busy else 9
                self._ovr_count = max(self._ovr_count, 1)
                fields.append("WCO:" + ",".join(["0.000"] * len(self.axes)))
            if self._ovr_count > 0:
                self._ovr_count -= 1
            else:
                self._ovr_count = 19 if busy else 9
                fields.append("Ov:100,100,100")
        return "<" + "|".join(fields) + ">"
