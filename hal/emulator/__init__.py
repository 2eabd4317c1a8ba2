"""The emulated gantry: a GRBL device on a pseudo-terminal (machine.py), an MJPEG server
(mjpeg.py) and the camera rendering the arena from the emulated head (camera.py)."""
