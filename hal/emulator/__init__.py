"""The emulated gantry: a GRBL device as a pure state machine (machine.py, split as GRBL's
sources are: parser.py, planner.py, state.py, reports.py, settings.py, faults.py) on a
pseudo-terminal (pty.py), an MJPEG server (mjpeg.py), the camera rendering the arena from the
emulated head (camera.py), and ``sagabot emulate-gantry``'s options turned into their settings
(options.py)."""
