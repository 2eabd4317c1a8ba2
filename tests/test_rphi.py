"""The rφ state space: intensity maps against closed-form optics, poses and (r, φ) both ways,
regions, and the network's clamped response."""

import math

import numpy as np
import pytest

from sagabot.evolution.analysis import rphi
from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.controller.network import EXCITATORY, INHIBITORY, Network, NetworkParams
from sagabot.model.eyes import SAMPLE_OFFSETS
from sagabot.model.params import ARENA_RADIUS, EYE_HEIGHT

EYES = Eyes(mount=0.7, accept=1.0)
GRID = rphi.Grid.default()


def closed_form(r, phi, accept, wall_height):
    """The value of an eye at distance r from the centre whose axis is radial, outward (φ = 0)
    or inward (φ = π), in a circular wall of radius 20: the fraction of its 16 samples that
    reach the white floor or ceiling before the wall; and how near the closest sample came to
    a floor or ceiling edge (radians)."""
    white, margin = 0, math.inf
    for az_offset, el_offset in SAMPLE_OFFSETS:
        alpha, elevation = az_offset * accept, el_offset * accept
        c, s = math.cos(alpha), math.sin(alpha)
        if phi == 0:
            reach = -r * c + math.sqrt(ARENA_RADIUS**2 - (r * s) ** 2)
        else:
            reach = r * c + math.sqrt(ARENA_RADIUS**2 - (r * s) ** 2)
        floor_edge = -math.atan(EYE_HEIGHT / reach)
        ceiling_edge = math.atan((wall_height - EYE_HEIGHT) / reach)
        white += elevation < floor_edge or elevation > ceiling_edge
        margin = min(margin, abs(elevation - floor_edge), abs(elevation - ceiling_edge))
    return white / 16, margin


#: Points where every sample is clear of an edge (values 0 to 1 between them).
CLEAR = [
    (5.0, 0.0, 0.0), (5.0, 10.0, 0.0), (5.0, 10.0, math.pi), (5.0, 14.0, 0.0),
    (5.0, 16.0, math.pi), (15.0, 0.0, 0.0), (15.0, 8.0, 0.0), (15.0, 14.0, 0.0),
    (15.0, 16.0, math.pi),
]  # fmt: skip


@pytest.mark.parametrize(("wall_height", "r", "phi"), CLEAR)
def test_the_intensity_map_matches_the_optics_in_closed_form(wall_height, r, phi):
    expected, margin = closed_form(r, phi, EYES.accept, wall_height)
    # The 36 flat panels stand within 0.08 of the circle: no sample may be near an edge.
    assert margin > 0.02, "a sample too near an edge for the closed form to decide"
    i = int(np.argmin(np.abs(GRID.r - r)))
    j = int(np.argmin(np.abs(GRID.phi - phi)))
    assert GRID.r[i] == r and GRID.phi[j] == pytest.approx(phi)
    for side in (0, 1):  # each eye over its own (r, φ): the same optics
        values = rphi.intensity_map(GRID, EYES, wall_height, side)
        assert values[i, j] == expected, (side, values[i, j], expected)


def test_poses_and_rphi_are_inverse_and_unreachable_points_are_marked():
    r, phi = GRID.points()
    r, phi = r[r > 0], phi[r > 0]  # at the centre φ has no radial line to start from
    for side in (0, 1):
        poses = rphi.pose_at(r, phi, EYES.mount, side)
        back = rphi.eye_rphi(poses, EYES.mount, side)
        np.testing.assert_allclose(back[:, 0], r, atol=1e-9)
        np.testing.assert_allclose(np.cos(back[:, 1] - phi), 1.0, atol=1e-9)
    values = rphi.intensity_map(GRID, EYES, 15.0)
    # r = 20 with the axis pointing in puts the robot's centre 22 out: beyond the wall.
    assert np.isnan(values[-1, np.argmin(np.abs(GRID.phi - np.pi))])
    assert not np.isnan(values[: len(GRID.r) // 2]).any()


def test_regions_are_the_distinct_input_pairs():
    parts = rphi.regions(GRID, EYES, 5.0)
    left = rphi.intensity_map(GRID, EYES, 5.0, 0)
    reachable = parts.labels >= 0
    assert (reachable == ~np.isnan(left)).all()
    np.testing.assert_array_equal(parts.pairs[parts.labels[reachable], 0], left[reachable])
    assert len(np.unique(parts.pairs, axis=0)) == len(parts.pairs) > 10


def test_the_clamped_network_settles_at_its_steady_state():
    """Left eye to L+ alone, noise off: L+ = tanh(2 tanh(left)), and nothing drives the rest."""
    network = Network(0, [(6, 8, EXCITATORY)])
    pairs = np.array([[0.5, 0.0], [1.0, 0.25], [0.0, 1.0]])
    motors = rphi.clamped_motors(network, pairs, NetworkParams(noise=0.0))
    np.testing.assert_allclose(motors[:, 0], np.tanh(2 * np.tanh(pairs[:, 0])), rtol=1e-12)
    np.testing.assert_array_equal(motors[:, 1], 0.0)


def test_the_clamped_response_is_what_the_robot_gets_and_noise_starts_loops():
    """The wheels the robot gets are the last time-slice's of each control timestep: a unit
    that a two-slice loop switches on and off every slice drives them as the robot sees it.
    And a self-exciting loop that only noise starts (unit 12 -> 12 -> L+) is started."""
    flicker = Network(1, [(6, 12, EXCITATORY), (12, 6, INHIBITORY), (12, 8, EXCITATORY)])
    quiet = NetworkParams(noise=0.0)
    from sagabot.evolution.controller.network import NetworkBatch

    batch = NetworkBatch([flicker], np.zeros(1, dtype=np.uint64), quiet)
    seen = [batch.step(np.zeros((1, 6)), np.array([[1.0, 0.0]]))[0, 0] for _ in range(50)]
    predicted = rphi.clamped_motors(flicker, np.array([[1.0, 0.0]]), quiet)[0, 0]
    assert predicted == pytest.approx(np.mean(seen[-25:]), abs=1e-12)
    latch = Network(1, [(12, 12, EXCITATORY), (12, 8, EXCITATORY)])
    assert rphi.clamped_motors(latch, np.array([[0.0, 0.0]]))[0, 0] > 0.9
