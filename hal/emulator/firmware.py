"""The real GRBL 1.1h firmware as a serial device: grbl-sim (the firmware's own sources compiled
for a PC) behind socat on a pseudo-terminal, with the head's position read from the simulated
steppers (grbl-sim's step file), not from what the firmware reports on the serial line.

This is a test peer, not part of the gantry: the project's tests and ``sagabot emulate-gantry
--firmware`` run the backend against it, so that the backend meets the firmware's behaviour
rather than our reading of it (hal/emulator/machine.py is held to it scenario by scenario,
tests/firmware/). The sources and the build script are not the project's: they live in a
``peers`` folder (``../shared/peers`` beside a development checkout, or ``$SAGABOT_PEERS``), whose
README says what grbl-sim does that a real board does not (a slow clock, garbled bytes, stuck
output, stepper freezes, no limit pins).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import os
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Mapping
from pathlib import Path

import serial

from sagabot.hal.gantry.config import GantryConfig
from sagabot.hal.gantry.protocol import parse_status

#: The environment variable that names the peers folder (holding ``build-grbl-sim`` and
#: ``grbl/``).
PEERS_ENV = "SAGABOT_PEERS"
_PR_SET_PDEATHSIG = 1
#: Simulated seconds between the step file's lines while a block runs.
STEP_INTERVAL = 0.005
#: Seconds to wait for the pseudo-terminal to appear, and for the banner after a soft reset.
START_TIMEOUT = 10.0
#: Seconds between looks at the step file.
_TAIL_POLL = 0.005
#: socat's dumps of what the client sends to the firmware, and of what the firmware sends back.
TO_FIRMWARE, FROM_FIRMWARE = "to_firmware.raw", "from_firmware.raw"
#: How many real-time bytes and lines each log keeps.
LOG_LENGTH = 100_000
_REALTIME = frozenset(b"?!~\x18\x85")
#: Seconds of a report in Jog or Run with the steppers still that mark grbl-sim's stepper freeze:
#: a race on its emulated status register (avr/interrupt.c's cli() and sei() on io.sreg from
#: both of its threads) can leave interrupts off for good, so that timers (the steppers) stop
#: while the serial line, which the simulator does not gate, goes on. Nothing sent clears it;
#: restart() does.
FREEZE = 1.0
#: How many positions the track keeps (about 50 s of motion at STEP_INTERVAL in real time).
TRACK_LENGTH = 20_000

#: Settings for a 3-axis GRBL 1.1h whose Z turns the camera's pan (degrees), as
#: configs/gantry_xyz.toml expects: machine positions in reports, no soft or hard limits and no
#: homing (grbl-sim has no limit pins), 250 steps/mm on X and Y and 10 steps/degree on the pan,
#: 6000 mm/min and 1500 mm/s^2 on X and Y, 36000 degrees/min and 30000 degrees/s^2 on the pan.
PAN_ON_Z = {
    10: 1,
    20: 0,
    21: 0,
    22: 0,
    100: 250,
    101: 250,
    102: 10,
    110: 6000,
    111: 6000,
    112: 36000,
    120: 1500,
    121: 1500,
    122: 30000,
    130: 400,
    131: 400,
    132: 72000,
}


def _die_with_parent() -> None:
    """In the child, before socat starts: end it (and so grbl-sim, whose terminal closes) when
    the thread that started it ends, a test process killed by a timeout included (Linux)."""
    with contextlib.suppress(OSError, AttributeError):
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)


class FirmwareError(RuntimeError):
    """grbl-sim cannot be built or started, or stopped answering while being set up."""


def for_config(
    config: GantryConfig,
    *,
    peers: str | os.PathLike[str] | None = None,
    config_name: str | None = None,
) -> FirmwareGantry:
    """GRBL 1.1h (grbl-sim, built from ``peers``: ``$SAGABOT_PEERS`` or ``../shared/peers`` by
    default) set up as the 3-axis machine ``config`` drives (PAN_ON_Z: no soft limits, so the
    config's own travel is the only one), the head at the arena's centre. FirmwareError where
    there is no peers folder, or the config does not put the pan on Z (the firmware has X, Y
    and Z only)."""
    name = config_name or "the default gantry config"
    if config.mapping.pan_axis != "Z":
        raise FirmwareError(
            f"GRBL 1.1h has the axes X, Y and Z, but {name} puts the pan on "
            f'{config.mapping.pan_axis}: give a config with pan_axis = "Z" under [mapping] '
            "(configs/gantry_xyz.toml)"
        )
    folder = Path(peers) if peers else peers_folder()
    if folder is None or not (folder / "build-grbl-sim").is_file():
        raise FirmwareError(
            f"no GRBL peers folder with build-grbl-sim at {folder or '../shared/peers'}: give "
            f"its path, or set ${PEERS_ENV}"
        )
    origin = config.mapping.origin
    return FirmwareGantry(build(folder), start=(origin[0], origin[1], config.mapping.pan_offset))


def peers_folder(repository: str | os.PathLike[str] | None = None) -> Path | None:
    """The peers folder: ``$SAGABOT_PEERS``, else ``../shared/peers`` beside ``repository``
    (by default the checkout holding this package, then the working directory); None where
    none holds grbl-sim's build script."""
    given = os.environ.get(PEERS_ENV)
    if given:
        candidates = [Path(given)]
    else:
        roots = [Path(repository)] if repository else [Path(__file__).resolve().parents[2]]
        roots.append(Path.cwd())
        candidates = [root.parent / "shared" / "peers" for root in roots]
    for folder in candidates:
        if (folder / "build-grbl-sim").is_file():
            return folder
    return None


def build(peers: str | os.PathLike[str], cache: str | os.PathLike[str] | None = None) -> Path:
    """grbl-sim built from the peers folder's sources into ``cache`` (the build script's default
    cache when None), reused where built from the same sources; FirmwareError with the build
    script's last words if it fails."""
    script = Path(peers) / "build-grbl-sim"
    command = ["bash", str(script)] + ([str(cache)] if cache is not None else [])
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    path = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
    if done.returncode != 0 or not path or not Path(path).is_file():
        tail = "\n".join(done.stderr.strip().splitlines()[-5:])
        raise FirmwareError(f"{script} failed (exit {done.returncode}): {tail}")
    return Path(path)


@dataclasses.dataclass(frozen=True)
class Settings:
    """What a FirmwareGantry's machine is: the axes it has, and its steps per unit per axis."""

    axes: str = "XYZ"
    steps_per_unit: tuple[float, float, float] = (250.0, 250.0, 10.0)


class FirmwareGantry:
    """GRBL 1.1h (grbl-sim) on a pseudo-terminal, set up and running until ``close``.

    Args:
      executable: grbl-sim's program (``build``).
      settings: ``$N=value`` settings written after the banner, in their order (PAN_ON_Z by
        default).
      start: machine X, Y, Z (mm, mm, degrees on a pan) the head is jogged to before a client
        connects (None: where the firmware starts, 0, 0, 0).
      folder: where the terminal's link, the step and block files and grbl-sim's EEPROM go (a
        new temporary folder by default, removed on close).

    ``port`` is the terminal a client opens; ``position`` the head's position from the step
    file (and the firmware's own reports); ``track`` every position with the wall-clock time it
    was read; ``realtime`` and ``said`` the client's real-time bytes and the firmware's lines,
    from socat's dumps.

    Raises:
      FirmwareError: socat or grbl-sim cannot be started, or the firmware does not take the
        settings.
    """

    def __init__(
        self,
        executable: str | os.PathLike[str],
        *,
        settings: Mapping[int, float] | None = None,
        start: tuple[float, float, float] | None = None,
        folder: str | os.PathLike[str] | None = None,
    ) -> None:
        if shutil.which("socat") is None:
            raise FirmwareError("socat is not installed (Debian: apt-get install socat)")
        self.executable = Path(executable)
        self._own_folder = folder is None
        self.folder = Path(tempfile.mkdtemp(prefix="grbl-sim-") if folder is None else folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        values = dict(PAN_ON_Z if settings is None else settings)
        steps = tuple(float(values.get(100 + i, 250.0)) for i in range(3))
        self.settings = Settings(steps_per_unit=steps)
        self.port = str(self.folder / "ttyGRBL")
        self._lock = threading.Lock()
        self._position = [0.0, 0.0, 0.0]
        self._last_change: float | None = None
        self.track: list[tuple[float, float, float, float]] = []
        self._realtime: list[tuple[float, bytes]] = []
        self._said: list[tuple[float, str]] = []
        self.run_started: float | None = None
        #: When grbl-sim's stepper freeze was seen (the simulator's own fault: a report in Jog
        #: or Run with the steppers still for FREEZE seconds), or None; a restart clears it.
        self.froze_at: float | None = None
        self._state = ""
        self._values, self._start_at = values, start
        self._generation = 0
        self._stop = threading.Event()
        self._process: subprocess.Popen[bytes] | None = None
        self._tail: threading.Thread | None = None
        try:
            self._launch()
        except BaseException:
            self.close()
            raise

    def restart(self) -> None:
        """Power-cycle grbl-sim (a new process on the same terminal path, its EEPROM kept) and
        set it up again: what a stepper freeze needs, which no command of the firmware clears."""
        self._end_process()
        with self._lock:
            self.froze_at = None
            self._state = ""
        self._launch()

    def _launch(self) -> None:
        self._generation += 1
        self._stop = threading.Event()
        self._start()
        self._tail = threading.Thread(target=self._tail_files, name="grbl-sim-tail")
        self._tail.daemon = True
        self._tail.start()
        self._set_up(self._values, self._start_at)

    # Starting and stopping.
    @property
    def step_file(self) -> Path:
        return self.folder / f"step.{self._generation}.out"

    @property
    def block_file(self) -> Path:
        return self.folder / f"block.{self._generation}.out"

    def _start(self) -> None:
        link = Path(self.port)
        link.unlink(missing_ok=True)
        # The step lines go to grbl-sim's standard error, which C leaves unbuffered: written to a
        # file of its own (-s), the line at the end of each motion sits in a buffer until the
        # next motion.
        program = f"stdbuf -i0 {self.executable} -n -t 1 -r {STEP_INTERVAL:g} -b {self.block_file}"
        if shutil.which("setpriv"):
            # grbl-sim goes on spinning a core when socat dies under it: let it die with socat.
            program = f"setpriv --pdeathsig KILL {program}"
        command = [
            "socat",
            "-r",
            str(self.folder / f"{TO_FIRMWARE}.{self._generation}"),
            "-R",
            str(self.folder / f"{FROM_FIRMWARE}.{self._generation}"),
            f"PTY,raw,echo=0,link={link}",
            f"EXEC:'{program}',pty,raw,echo=0",
        ]
        with open(self.step_file, "wb") as steps:
            self._process = subprocess.Popen(
                command,
                cwd=self.folder,  # grbl-sim keeps its settings in EEPROM.DAT here
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=steps,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        deadline = time.monotonic() + START_TIMEOUT
        while not link.exists():
            if self._process.poll() is not None:
                said = self.step_file.read_text(errors="replace").strip()
                raise FirmwareError(f"socat with grbl-sim ended at once: {said}")
            if time.monotonic() > deadline:
                raise FirmwareError(f"no terminal at {link} within {START_TIMEOUT:g} s")
            time.sleep(0.01)

    def close(self) -> None:
        """End socat and grbl-sim (by their process group) and remove the temporary folder."""
        self._end_process()
        if self._own_folder:
            shutil.rmtree(self.folder, ignore_errors=True)

    def _end_process(self) -> None:
        self._stop.set()
        if self._tail is not None:
            self._tail.join(timeout=1.0)
        process = self._process
        if process is not None and process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout=2.0)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(process.pid, signal.SIGKILL)
                process.wait(timeout=2.0)

    def __enter__(self) -> FirmwareGantry:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # Setting it up, as an operator would before a session.
    def _set_up(self, values: Mapping[int, float], start: tuple[float, float, float] | None):
        with serial.Serial(self.port, 115200, timeout=0.05) as link:
            self._reset(link)
            for key, value in values.items():
                self._command(link, f"${key}={value:g}")
            if start is not None:
                x, y, z = start
                self._command(link, f"$J=G53 X{x:.3f} Y{y:.3f} Z{z:.3f} F6000")
                self._wait_idle(link, at=start)
        with self._lock:
            self.run_started = None  # the run is the client's, not this set-up move

    def _reset(self, link: serial.Serial) -> None:
        """Soft-reset and wait for the banner: the one printed at start-up can be lost before
        the terminal is opened."""
        deadline = time.monotonic() + START_TIMEOUT
        seen = b""
        while time.monotonic() < deadline:
            link.write(b"\x18")
            until = time.monotonic() + 1.5
            while time.monotonic() < until:
                seen += link.read(256)
                if b"Grbl 1.1" in seen:
                    time.sleep(0.1)
                    link.reset_input_buffer()
                    return
        raise FirmwareError(f"no GRBL banner from grbl-sim within {START_TIMEOUT:g} s: {seen!r}")

    def _command(self, link: serial.Serial, line: str) -> None:
        link.write(line.encode("ascii") + b"\n")
        answer = self._answer(link)
        if answer != "ok":
            raise FirmwareError(f"grbl-sim answered {answer!r} to {line!r}")

    def _answer(self, link: serial.Serial) -> str:
        deadline = time.monotonic() + START_TIMEOUT
        text = b""
        while time.monotonic() < deadline:
            text += link.read(256)
            for line in text.split(b"\n"):
                word = line.strip().decode(errors="replace")
                if word == "ok" or word.startswith(("error:", "ALARM:")):
                    return word
        raise FirmwareError(f"no answer from grbl-sim within {START_TIMEOUT:g} s: {text!r}")

    def _wait_idle(self, link: serial.Serial, *, at: tuple[float, float, float]) -> None:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            link.write(b"?")
            time.sleep(0.1)
            report = link.read(1024).decode(errors="replace")
            if "<Idle" in report and all(
                abs(p - q) < 1e-3 for p, q in zip(self.position, at, strict=True)
            ):
                return
        raise FirmwareError(f"grbl-sim did not reach {at} within 60 s")

    # What the head and the link do, as grbl-sim and socat write it down.
    @property
    def position(self) -> list[float]:
        """The head's position now, X, Y, Z in machine units (mm, or degrees on a pan axis):
        the simulated steppers' while a motion runs, and where the firmware's newest status
        report is newer, its MPos (grbl-sim writes no step line for the last few segments of a
        motion that ends by itself: it writes one when the stepper has taken its block from the
        planner, up to 60 ms of motion before the block's end)."""
        with self._lock:
            return list(self._position)

    @property
    def last_moving(self) -> float | None:
        """When the position last changed (time.monotonic()), or None."""
        with self._lock:
            return self._last_change

    @property
    def realtime(self) -> list[tuple[float, bytes]]:
        """(time.monotonic() when read, byte) of each real-time byte the client sent (``?``,
        ``!``, ``~``, 0x18, 0x85), oldest first: a copy."""
        with self._lock:
            return list(self._realtime)

    @property
    def said(self) -> list[tuple[float, str]]:
        """(time.monotonic() when read, line) of each line the firmware sent (status reports,
        answers, alarms, messages): a copy."""
        with self._lock:
            return list(self._said)

    def _tail_files(self) -> None:
        """Read the step file and socat's dumps of both directions as they are written."""
        tails = [
            (self.step_file, self._take_step_line, b"\n"),
            (self.folder / f"{TO_FIRMWARE}.{self._generation}", self._take_realtime, None),
            (self.folder / f"{FROM_FIRMWARE}.{self._generation}", self._take_said, b"\n"),
        ]
        files: dict[Path, object] = {}
        partial = {path: b"" for path, _, _ in tails}
        with contextlib.ExitStack() as stack:
            while not self._stop.is_set():
                idle = True
                for path, take, separator in tails:
                    if path not in files:
                        if not path.exists():
                            continue
                        files[path] = stack.enter_context(open(path, "rb"))
                    data = files[path].read()
                    if not data:
                        continue
                    idle = False
                    now = time.monotonic()
                    if separator is None:
                        take(data, now)
                        continue
                    lines = (partial[path] + data).split(separator)
                    partial[path] = lines.pop()
                    for line in lines:
                        take(line, now)
                if idle:
                    self._stop.wait(_TAIL_POLL)

    def _moved(self, units: list[float], now: float) -> None:
        """The caller holds the lock."""
        if units != self._position:
            self._last_change = now
            if self.run_started is None:
                self.run_started = now
        self._position = units
        self.track.append((now, *units))
        del self.track[:-TRACK_LENGTH]

    def _take_step_line(self, line: bytes, now: float) -> None:
        fields = line.split()
        if line.startswith(b"#") or len(fields) < 4:
            return  # a block's header, or socat's own words
        try:
            steps = [int(value.rstrip(b",")) for value in fields[1:4]]
        except ValueError:
            return
        units = [s / k for s, k in zip(steps, self.settings.steps_per_unit, strict=True)]
        with self._lock:
            self._moved(units, now)

    def _take_realtime(self, data: bytes, now: float) -> None:
        """What the client sent: its real-time bytes are logged (no line holds one)."""
        with self._lock:
            self._realtime += [(now, bytes([byte])) for byte in data if byte in _REALTIME]
            del self._realtime[:-LOG_LENGTH]

    def _take_said(self, line: bytes, now: float) -> None:
        text = line.strip().decode(errors="replace")
        if not text:
            return
        with self._lock:
            self._said.append((now, text))
            del self._said[:-LOG_LENGTH]
            if not (text.startswith("<") and text.endswith(">")):
                return
            try:
                report = parse_status(text)
            except ValueError:
                return  # a garbled report (grbl-sim's own fault): the step file still tells
            if report.mpos is not None and len(report.mpos) == 3:
                self._moved(list(report.mpos), now)
            self._state = report.state
            still = now - (self._last_change or now)
            if report.state in ("Jog", "Run") and still >= FREEZE and self.froze_at is None:
                self.froze_at = now
