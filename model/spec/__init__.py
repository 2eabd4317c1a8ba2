"""The parts of the MuJoCo model, each built into an ``mujoco.MjSpec``: the arena, the robot's
body, and its drive (``drives``: the swappable part that roots the robot in the world and moves
it). ``sagabot.model.mjcf`` puts them together."""
