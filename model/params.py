"""Named defaults of the robot, the arena and the physics, in arena units.

Everything the paper fixes is marked *paper*; everything it leaves open is a named value here,
chosen as docs/concepts/model.md explains. Lengths are arena units (robot radius 2, arena
radius 20); the MJCF is in metres, ``scale`` metres per unit (default 1 unit = 1 cm). Angles are
radians; time is seconds unless a name says "steps".
"""

from __future__ import annotations

import dataclasses
import math

from sagabot.files.config import is_int, is_number

# *paper*: the robot and the arena.
ROBOT_RADIUS = 2.0
ROBOT_HEIGHT = 4.0
ARENA_RADIUS = 20.0
WALL_HEIGHT = 15.0
#: Wall heights the batch accepts: the paper's 5 to 40 (a lower wall would put the eyes at or
#: above the ceiling).
WALL_HEIGHT_RANGE = (5.0, 40.0)
#: Largest distance of the robot's centre from the arena's centre (the paper's max |r|).
MAX_CENTRE_DISTANCE = ARENA_RADIUS - ROBOT_RADIUS

# Open: photoreceptors (see model/eyes.py for the optical geometry).
EYE_HEIGHT = 3.0
#: Mounting angle from the forward midline; the left eye sits at +angle, the right at -angle.
MOUNT_RANGE = (0.0, math.pi)
#: Full acceptance angle of one photoreceptor's square field of view.
ACCEPT_RANGE = (math.pi / 36.0, math.pi / 2.0)


#: MuJoCo's integrators, solvers and the features this model can do without, by MJCF name.
INTEGRATORS = ("Euler", "RK4", "implicit", "implicitfast")
SOLVERS = ("Newton", "CG", "PGS")
CONES = ("pyramidal", "elliptic")
WHEEL_SHAPES = ("cylinder", "sphere")
#: How the robot moves (``WorldParams.drive``): on two driven wheels and two castors on the
#: floor, or as a body on slide x, slide y and hinge z joints driven through the wheels' contact
#: points, with no floor contacts and no gravity (model/spec/planar.py).
DRIVES = ("wheels", "planar")
#: Each drive's own physics, where ``WorldParams`` names none: substeps per control timestep and
#: integrator. The wheels' stiff floor contacts take 10 ms Euler steps; the planar drive holds
#: to the wheels' 1 ms reference at 20 ms implicit steps (``sagabot bench fidelity``).
DRIVE_PHYSICS = {"wheels": (10, "Euler"), "planar": (5, "implicitfast")}
#: Turning these off changes nothing this model relies on: it has no equality constraints, no
#: joint friction loss and no parent-child contacts (its contact bits exclude them), its
#: commands are clipped to the control range before they are set, and ``eulerdamp`` only
#: matters to the Euler integrator's damping of the whiskers.
DISABLE_FLAGS = (
    "equality",
    "frictionloss",
    "filterparent",
    "clampctrl",
    "eulerdamp",
    "warmstart",
    "refsafe",
)


@dataclasses.dataclass(frozen=True)
class WorldParams:
    """The physical world's parameters. Arena units, radians, seconds."""

    scale: float = 0.01
    """Metres per arena unit."""
    drive: str = "wheels"
    """How the robot moves: one of DRIVES. "wheels": two driven wheels and two castors rolling
    on the floor (the reference); "planar": the same body on planar joints, each wheel's
    command driving its contact point along its rolling direction, with no floor (cheaper)."""
    # Open: the drive. Top speed 0.9 units per control timestep: 16 units in 18 timesteps.
    top_speed: float = 9.0
    """Forward speed at full motor command, units per second."""
    control_dt: float = 0.1
    """Seconds per control timestep."""
    substeps: int | None = None
    """Physics substeps per control timestep (physics dt = control_dt / substeps); None: the
    drive's own (DRIVE_PHYSICS; ``physics_substeps``)."""
    wheel_radius: float = 0.8
    wheel_base: float = 3.0
    """Distance between the two drive wheels' contact points."""
    wheel_friction: float = 1.0
    body_mass: float = 0.2
    """Chassis mass in kilograms."""
    # Open: the tactile sensors.
    bumper_half_arc: float = math.pi / 3.0
    """Each bumper bar covers +-this angle about the front (or back) of the body."""
    whisker_length: float = 1.5
    """Whisker length beyond the body surface."""
    whisker_stiffness: float = 2e-4
    """Whisker hinge spring, newton metres per radian at the reference scale of 1 cm a unit (the
    model scales forces with ``scale``: see model/mjcf.py)."""
    # Open: noise. Uniform, zero mean; amplitudes relative to full scale.
    motor_noise: float = 0.05
    """Added to each wheel command (range [-1, 1]) every control timestep."""
    motion_noise: float = 0.05
    """Random planar push on the chassis, as a fraction of the acceleration to top speed in one
    control timestep, per axis, drawn every control timestep."""
    wall_segments: int = 36
    """Number of flat panels that make the circular wall; their inner faces are tangent to the
    circle of radius 20, so the corners stand 20 / cos(pi / 36) = 20.08 from the centre. Ray
    casting costs grow with the number of geoms: 36 panels keep sensing within 25% of physics."""
    wall_height_max: float = WALL_HEIGHT_RANGE[1]
    # *paper*: the photoreceptors' sampling.
    supersample: int = 4
    """s: each photoreceptor reads s x s sample directions across its acceptance angle (the
    paper's 4 x 4, 17 levels); more measures what the sampling costs a controller (its value is
    then one of s² + 1 levels, which a network evolved at 4 x 4 has not met)."""
    # Open: how the physics is integrated (``sagabot bench fidelity`` holds each choice to a fine
    # reference).
    integrator: str | None = None
    """MuJoCo's integrator: one of INTEGRATORS; None: the drive's own (DRIVE_PHYSICS;
    ``physics_integrator``)."""
    solver: str = "Newton"
    """MuJoCo's constraint solver: one of SOLVERS."""
    cone: str = "pyramidal"
    """MuJoCo's friction cone: one of CONES."""
    solver_iterations: int = 100
    """The solver's most iterations per substep (MuJoCo's default)."""
    solver_tolerance: float = 1e-8
    """The solver's early-termination tolerance (MuJoCo's default)."""
    wheel_shape: str = "cylinder"
    """The drive wheels' collision geometry: a cylinder (two floor contacts each) or a sphere of
    the wheel's radius (one contact each); one of WHEEL_SHAPES."""
    disabled: tuple[str, ...] = ()
    """MuJoCo features turned off (``<flag NAME="disable"/>``), each one of DISABLE_FLAGS."""

    def __post_init__(self) -> None:
        positive = (
            "scale",
            "top_speed",
            "control_dt",
            "wheel_radius",
            "wheel_base",
            "wheel_friction",
            "body_mass",
            "bumper_half_arc",
            "whisker_length",
            "whisker_stiffness",
            "wall_height_max",
        )
        for name in positive:
            value = getattr(self, name)
            if not (is_number(value) and value > 0):
                raise ValueError(f"WorldParams.{name} must be a positive number, got {value!r}")
        if not (is_int(self.supersample) and 1 <= self.supersample <= 64):
            raise ValueError(
                f"WorldParams.supersample must be an integer in [1, 64], got {self.supersample!r}"
            )
        if self.substeps is not None and not (is_int(self.substeps) and self.substeps >= 1):
            raise ValueError(f"WorldParams.substeps must be an integer >= 1, got {self.substeps!r}")
        for name in ("motor_noise", "motion_noise"):
            value = getattr(self, name)
            if not (is_number(value) and 0 <= value <= 1):
                raise ValueError(f"WorldParams.{name} must be in [0, 1], got {value!r}")
        if not (is_int(self.wall_segments) and self.wall_segments >= 16):
            raise ValueError(
                f"WorldParams.wall_segments must be an integer >= 16, got {self.wall_segments!r}"
            )
        if self.wall_height_max < WALL_HEIGHT_RANGE[0]:
            raise ValueError(
                f"WorldParams.wall_height_max must be >= {WALL_HEIGHT_RANGE[0]:g}, "
                f"got {self.wall_height_max!r}"
            )
        for name, allowed in (
            ("drive", DRIVES),
            ("solver", SOLVERS),
            ("cone", CONES),
            ("wheel_shape", WHEEL_SHAPES),
        ):
            if getattr(self, name) not in allowed:
                raise ValueError(
                    f"WorldParams.{name} must be one of {', '.join(allowed)}, "
                    f"got {getattr(self, name)!r}"
                )
        if self.integrator is not None and self.integrator not in INTEGRATORS:
            raise ValueError(
                f"WorldParams.integrator must be one of {', '.join(INTEGRATORS)}, "
                f"got {self.integrator!r}"
            )
        if not (is_int(self.solver_iterations) and self.solver_iterations >= 1):
            raise ValueError(
                "WorldParams.solver_iterations must be an integer >= 1, "
                f"got {self.solver_iterations!r}"
            )
        if not (is_number(self.solver_tolerance) and self.solver_tolerance >= 0):
            raise ValueError(
                f"WorldParams.solver_tolerance must be a number >= 0, got {self.solver_tolerance!r}"
            )
        if not isinstance(self.disabled, tuple) or any(
            flag not in DISABLE_FLAGS for flag in self.disabled
        ):
            raise ValueError(
                f"WorldParams.disabled must be a tuple of {', '.join(DISABLE_FLAGS)}, "
                f"got {self.disabled!r}"
            )
        if self.wheel_base >= 2 * ROBOT_RADIUS:
            raise ValueError(
                f"WorldParams.wheel_base must be below the body diameter {2 * ROBOT_RADIUS}, "
                f"got {self.wheel_base!r}"
            )
        if not 0 < self.bumper_half_arc < math.pi / 2:
            raise ValueError(
                f"WorldParams.bumper_half_arc must be in (0, pi/2), got {self.bumper_half_arc!r}"
            )

    @property
    def physics_substeps(self) -> int:
        """Physics substeps per control timestep: ``substeps``, or the drive's own."""
        return DRIVE_PHYSICS[self.drive][0] if self.substeps is None else self.substeps

    @property
    def physics_integrator(self) -> str:
        """MuJoCo's integrator: ``integrator``, or the drive's own."""
        return DRIVE_PHYSICS[self.drive][1] if self.integrator is None else self.integrator

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.physics_substeps

    @property
    def wheel_speed_max(self) -> float:
        """Wheel angular speed at full command, radians per second."""
        return self.top_speed / self.wheel_radius
