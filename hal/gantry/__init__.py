"""The gantry backend and its parts: the backend (backend.py), the GRBL protocol (protocol.py),
the motion of a control timestep (motion.py), the kinematics without physics (kinematics.py),
the motion watchdog's rule (watchdog.py), the configuration (config.py), the camera's
calibration (calibration.py) and the frame grabber (framegrab.py)."""
