"""The photoreceptors' sampling: s x s sample directions (the paper's 4 x 4, or finer to measure
what the sampling costs), the geometry of a low wall against the rows nearest the optical axis,
and what an eye reads at the arena's centre."""

import math

import numpy as np
import pytest

from sagabot.evolution.analysis.sampling import centre_readings, nearest_row, wall_extent
from sagabot.evolution.controller.genotype import Eyes
from sagabot.evolution.task import near_wall_poses
from sagabot.hal.sim import SimBackend
from sagabot.model.eyes import sample_offsets
from sagabot.model.params import WorldParams


def test_the_offsets_are_the_centres_of_s_by_s_sub_squares():
    offsets = sample_offsets(8)
    assert offsets.shape == (64, 2)
    assert np.allclose(np.unique(offsets[:, 0]), (np.arange(8) + 0.5) / 8 - 0.5)
    assert np.allclose(sample_offsets(4), sample_offsets()) and len(sample_offsets(1)) == 1


@pytest.mark.parametrize("supersample", [4, 8])
def test_the_sight_model_reads_what_the_rays_give_at_any_sampling(supersample):
    """The fast path (decided from the arena's geometry) equals casting every ray, at 64
    samples an eye as at 16, at the wall heights where the rows leave the wall."""
    n = 48
    rng = np.random.default_rng(supersample)
    with SimBackend(n, config=WorldParams(supersample=supersample)) as robots:
        robots.set_eyes(rng.uniform(0, math.pi, n), rng.uniform(math.pi / 36, math.pi / 2, n))
        heights = rng.choice([5.0, 6.0, 7.5, 15.0, 40.0], n)
        robots.reset(near_wall_poses(rng, n), wall_heights=heights, seeds=np.arange(n))
        for _ in range(3):
            world = robots.world
            photo = robots.read().photo
            cast = world.cast_sight().sum(axis=2) / supersample**2
            assert np.array_equal(photo, cast)
            assert np.isin(photo * supersample**2, np.arange(supersample**2 + 1)).all()
            robots.drive(rng.uniform(-1, 1, (n, 2)))
            robots.step()


def test_from_the_centre_a_wide_eye_sees_no_wall_of_height_5_or_6():
    """The wall spans atan(3/18) below an eye at height 3 and atan((h-3)/18) above it; the rows
    nearest the axis lie at a/8: for a = 79 degrees (9.9) no row meets a wall of 5 or 6."""
    below, above = wall_extent(5.0)
    assert below == pytest.approx(math.degrees(math.atan(3 / 18)))  # 9.46
    assert above == pytest.approx(math.degrees(math.atan(2 / 18)))  # 6.34
    wide = Eyes(mount=2.43, accept=math.radians(79.0))
    assert nearest_row(wide.accept) == pytest.approx(79.0 / 8)
    assert centre_readings(wide, (5.0, 6.0, 7.5, 15.0)) == [1.0, 1.0, 0.75, 0.5]
    # 8 x 8 puts a row at a/16 = 4.9 degrees, inside the wall's band: the wall is seen.
    assert centre_readings(wide, (5.0,), supersample=8)[0] < 1.0
    # A narrow eye (a/8 = 5 degrees) sees the wall of height 5 under 4 x 4 too.
    narrow = Eyes(mount=2.43, accept=math.radians(40.0))
    assert centre_readings(narrow, (5.0,))[0] < 1.0


def test_a_sampling_other_than_the_paper_s_is_refused_where_it_cannot_be_had():
    with pytest.raises(ValueError, match="supersample must be an integer in \\[1, 64\\]"):
        WorldParams(supersample=0)
    with pytest.raises(ValueError, match="photo_mode 'camera' samples the paper's 4 x 4"):
        SimBackend(1, config=WorldParams(supersample=8), photo_mode="camera")


def test_a_sample_row_meets_the_wall_down_to_the_height_whose_top_it_sees():
    """Rows lie at (2i + 1) a / 2s above the axis; a row at b degrees meets the wall from the
    centre down to the height 3 + 18 tan b, where the wall's top is b above the axis."""
    from sagabot.evolution.analysis.sampling import meets_down_to, row_angles

    assert row_angles(math.radians(80.0)) == pytest.approx([10.0, 30.0])
    assert row_angles(math.radians(80.0), 8) == pytest.approx([5.0, 15.0, 25.0, 35.0])
    for height in (5.0, 6.0, 7.5, 15.0):
        assert meets_down_to(wall_extent(height)[1]) == pytest.approx(height)
    # The example's eyes (79 degrees): the nearest rows leave the wall below 6.1, the top ones
    # below 13.2.
    near, top = (meets_down_to(b) for b in row_angles(math.radians(79.0)))
    assert (round(near, 1), round(top, 1)) == (6.1, 13.2)


def test_an_odd_sampling_has_a_row_on_the_axis():
    from sagabot.evolution.analysis.sampling import row_angles

    assert row_angles(math.radians(90.0), 3) == pytest.approx([0.0, 30.0])
