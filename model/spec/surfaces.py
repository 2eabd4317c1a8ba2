"""What each surface is to the eyes and to contacts: geom groups, contact bits, the friction
and softness of contacts.

Geom groups: 0 the floor and wall, 3 the ceiling (what the eyes see); 1 the chassis, 2 the
wheels, castors and whiskers (the robot, which the eyes never see and the top-down view shows);
4 the touch sensors' volumes, which MuJoCo's viewer hides by default.

Contact filtering: the parts that roll on the floor (wheels, castors) touch only the floor, the
chassis and whiskers only the wall.
"""

from __future__ import annotations

GROUP_ARENA = 0
GROUP_CHASSIS = 1
GROUP_PARTS = 2
GROUP_CEILING = 3
GROUP_TOUCH = 4
#: Geom groups the photoreceptors see.
EYE_GROUPS = (GROUP_ARENA, GROUP_CEILING)

#: ``conaffinity`` of the floor, ``contype`` of what rolls on it.
FLOOR_BIT = 1
#: ``conaffinity`` of the wall, ``contype`` of what bumps into it.
WALL_BIT = 2

#: MuJoCo's default contact softness width, metres.
CONTACT_WIDTH = 0.001
#: Sliding friction between the body or whiskers and the wall: low, so the robot slides along it.
WALL_FRICTION = 0.2
