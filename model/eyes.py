"""The photoreceptors' optics, shared by every way of sampling them (rays, rendered pixels, a
camera on the gantry).

Each robot has two photoreceptors at height EYE_HEIGHT on the body surface, the left one at
mounting angle +m from the forward midline and the right one at -m. Optical axis: horizontal,
pointing radially out of the body at the mounting point. The field of view is a square pixel of
side a (the acceptance angle) in azimuth and elevation about that axis; 4 x 4 regular
supersampling puts one sample direction at the centre of each of its 16 sub-squares, at offsets
(i + 1/2)/4 - 1/2 of a in azimuth and in elevation. A photoreceptor's value is the fraction of its
16 samples that see white: one of the 17 levels k/16.
"""

from __future__ import annotations

import numpy as np

from sagabot.model.params import ACCEPT_RANGE, EYE_HEIGHT, MOUNT_RANGE, ROBOT_RADIUS

#: *paper*: 4 x 4 sample directions per photoreceptor (``WorldParams.supersample`` may ask for
#: more, to measure what the sampling costs).
SUPERSAMPLE = 4
SAMPLES = SUPERSAMPLE * SUPERSAMPLE
LEVELS = SAMPLES + 1


def sample_offsets(supersample: int = SUPERSAMPLE) -> np.ndarray:
    """(s², 2) azimuth and elevation offsets in units of the acceptance angle of s x s regular
    supersampling, at (i + 1/2)/s - 1/2; azimuth varies fastest."""
    grid = (np.arange(supersample) + 0.5) / supersample - 0.5
    return np.stack(np.meshgrid(grid, grid[::-1]), axis=-1).reshape(supersample * supersample, 2)


#: (16, 2) the paper's offsets.
SAMPLE_OFFSETS = sample_offsets()

__all__ = [
    "ACCEPT_RANGE",
    "LEVELS",
    "MOUNT_RANGE",
    "SAMPLES",
    "eye_axes",
    "eye_rays_body",
]


def eye_axes(mount: np.ndarray) -> np.ndarray:
    """(N, 2) azimuths of the left and right optical axes in the body frame, radians."""
    mount = np.asarray(mount, dtype=np.float64)
    return np.stack([mount, -mount], axis=-1)


def sample_angles(accept: np.ndarray, supersample: int = SUPERSAMPLE) -> np.ndarray:
    """(N, s², 2) azimuth and elevation of each sample relative to its optical axis (s x s
    samples; the paper's 4 x 4 by default)."""
    accept = np.asarray(accept, dtype=np.float64)
    offsets = SAMPLE_OFFSETS if supersample == SUPERSAMPLE else sample_offsets(supersample)
    return accept[:, None, None] * offsets[None, :, :]


def eye_rays_body(
    mount: np.ndarray, accept: np.ndarray, supersample: int = SUPERSAMPLE
) -> tuple[np.ndarray, np.ndarray]:
    """Sample rays of both photoreceptors in the body frame, arena units.

    Args:
      mount: (N,) mounting angles, radians.
      accept: (N,) acceptance angles, radians.
      supersample: s, for s x s sample directions (the paper's 4).

    Returns:
      origins (N, 2, 3): each photoreceptor's position, left then right.
      directions (N, 2, s², 3): unit sample directions.
    """
    axes = eye_axes(mount)
    origins = np.stack(
        [
            ROBOT_RADIUS * np.cos(axes),
            ROBOT_RADIUS * np.sin(axes),
            np.full(axes.shape, EYE_HEIGHT),
        ],
        axis=-1,
    )
    offsets = sample_angles(accept, supersample)
    az = axes[:, :, None] + offsets[:, None, :, 0]
    el = np.broadcast_to(offsets[:, None, :, 1], az.shape)
    directions = np.stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)], axis=-1)
    return origins, directions
