"""Trial videos, frames and trajectory plots: files, geometry of the overlays, atomic writes."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from matplotlib.figure import Figure

from sagabot.evolution.figures import plot_trajectory
from sagabot.model import render
from sagabot.model.render import (
    TopView,
    TrialRecorder,
    TrialRenderer,
    write_trial_frame,
    write_trial_video,
)
from sagabot.model.world import World

START = (-12.0, 0.0, 0.0)
STEPS = 15
SIZE = 320
WALL = 15.0


def _world(n: int = 1) -> World:
    world = World(n, nthread=1)
    poses = np.array([START] + [(5.0, 5.0 * k, 1.0) for k in range(1, n)])
    world.reset(poses, np.full(n, WALL), np.arange(1, n + 1, dtype=np.uint64))
    return world


@pytest.fixture(scope="module")
def trial() -> TrialRecorder:
    """A robot driven straight ahead from START: one record after the reset and one per step."""
    world = _world()
    recorder = TrialRecorder(world)
    recorder.record()
    for _ in range(STEPS):
        world.step(np.ones((1, 2)))
        recorder.record()
    return recorder


def _disk(image: np.ndarray, centre: np.ndarray, radius: float) -> np.ndarray:
    """(K, 3) pixels of ``image`` within ``radius`` pixels of ``centre`` = (u, v)."""
    v, u = np.mgrid[: image.shape[0], : image.shape[1]]
    return image[np.hypot(u - centre[0], v - centre[1]) <= radius]


def _grey(image: np.ndarray, xy: tuple[float, float], view: TopView) -> float:
    """Mean grey level of the 3 x 3 patch at arena point ``xy``."""
    u, v = np.round(view.pixels(np.array(xy))).astype(int)
    assert min(u, v) >= 1 and max(u, v) < view.size - 1, xy
    return float(image[v - 1 : v + 2, u - 1 : u + 2].mean())


def _ring(radius: float, degrees: tuple[float, ...]) -> list[tuple[float, float]]:
    return [
        (radius * math.cos(math.radians(a)), radius * math.sin(math.radians(a))) for a in degrees
    ]


# Angles clear of the top corners (the inset) and of the robot's path along y = 0.
RING_ANGLES = (30.0, 60.0, 90.0, 120.0, 210.0, 240.0, 270.0, 300.0, 330.0)


def _read_video(path: Path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    assert capture.isOpened(), path
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    return frames


def test_recorder_arrays(trial: TrialRecorder) -> None:
    assert len(trial) == STEPS + 1
    assert trial.poses.shape == (STEPS + 1, 3)
    assert trial.photo.shape == (STEPS + 1, 2)
    assert trial.qpos.shape == (STEPS + 1, trial.model.nq)
    np.testing.assert_allclose(trial.poses[0], START, atol=1e-9)
    np.testing.assert_allclose(trial.times, 0.1 * np.arange(STEPS + 1), atol=1e-12)
    # Full speed ahead: it moves forward along +x, staying near y = 0.
    assert trial.poses[-1, 0] > START[0] + 8
    assert abs(trial.poses[-1, 1]) < 2
    levels = trial.photo * 16
    np.testing.assert_allclose(levels, np.round(levels))


def test_recorder_takes_its_robot_and_given_photo() -> None:
    world = _world(2)
    world.step(np.array([[1.0, 0.5], [0.5, 1.0]]))
    recorder = TrialRecorder(world, robot=1)
    photo = world.photo()
    recorder.record(photo=photo)
    recorder.record(photo=np.array([0.25, 0.5]))
    recorder.record()
    np.testing.assert_array_equal(recorder.poses[0], world.poses()[1])
    np.testing.assert_array_equal(recorder.photo, [photo[1], [0.25, 0.5], photo[1]])
    np.testing.assert_array_equal(recorder.qpos[0], world.batch.get_data(1).qpos)
    with pytest.raises(ValueError, match=r"photo must have shape .*got \(3,\)"):
        recorder.record(photo=np.zeros(3))
    with pytest.raises(ValueError, match=r"robot must be in \[0, 2\), got 2"):
        TrialRecorder(world, robot=2)
    recorder.clear()
    assert len(recorder) == 0 and recorder.poses.shape == (0, 3)


def test_frame_overlays_line_up_with_the_rendered_robot(trial: TrialRecorder) -> None:
    with TrialRenderer(trial, size=SIZE) as frames:
        first, last = frames.frame(0), frames.frame(-1)
        plain = TrialRenderer(trial, size=SIZE, inset=False)
        try:
            last_plain = plain.frame(-1)
        finally:
            plain.close()
        view = frames.view
    ppu = view.pixels_per_unit
    assert ppu == pytest.approx(SIZE / 43.0)
    b, g, r = (last.astype(int)[..., k] for k in range(3))
    # The robot as MuJoCo drew it (red body) plus the arrow on it (green) is the body's disk:
    # its centroid is the pose mapped to pixels and its area that of a radius-2 disk.
    arrow = (g > 120) & (r < 90) & (b < 90)
    body = ((r > 150) & (g < 110) & (b < 90)) | arrow
    vs, us = np.nonzero(body)
    centre = view.pixels(trial.poses[-1, :2])
    assert np.hypot(us.mean() - centre[0], vs.mean() - centre[1]) < 1.0
    assert math.sqrt(body.sum() / math.pi) == pytest.approx(2 * ppu, rel=0.1)
    # The arrow: centred on the centre, as long as the diameter, its head in front.
    vs, us = np.nonzero(arrow)
    heading = trial.poses[-1, 2]
    along = (us - centre[0]) * math.cos(heading) - (vs - centre[1]) * math.sin(heading)
    assert along.max() == pytest.approx(2 * ppu, abs=2.5)
    assert along.min() == pytest.approx(-2 * ppu, abs=2.5)
    assert along.mean() > 0.5
    # The trail passes through the start in the last frame; there is none in the first.
    trail = lambda image: (image[..., 2] > 150) & (image[..., 0] > 150) & (image[..., 1] < 110)  # noqa: E731
    assert not trail(first.astype(int)).any()
    near_start = _disk(last.astype(int), view.pixels(np.array(START[:2])), 0.6 * ppu)
    assert trail(near_start[None]).sum() >= 3
    # The wall: dark at radius 20.5, white floor just inside and just outside it.
    for xy in _ring(20.5, RING_ANGLES):
        assert _grey(last, xy, view) < 60, xy
    # (Outside the wall only off the axes: the view's edge is at 21.5 from the centre.)
    for xy in _ring(19.3, RING_ANGLES) + _ring(21.7, (30.0, 120.0, 210.0, 300.0)):
        assert _grey(last, xy, view) > 200, xy
    # The inset's grey squares show the photoreceptor values; without it the corners are floor.
    for (x0, y0, x1, y1), value in zip(render._eye_squares(SIZE), trial.photo[-1], strict=True):
        np.testing.assert_array_equal(last[y0 : y1 + 1, x0 : x1 + 1], round(255 * value))
        assert last_plain[y0 : y1 + 1, x0 : x1 + 1].min() > 200
    differs = np.nonzero((last != last_plain).any(axis=-1))
    corner = 0.16 * SIZE
    assert (
        (np.minimum(differs[1], SIZE - 1 - differs[1]) < corner) & (differs[0] < corner)
        | (differs[0] > SIZE - 1 - corner)  # the clock, bottom left
    ).all()


@pytest.mark.parametrize("suffix", [".webm", ".mp4"])
def test_video_frames(trial: TrialRecorder, tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"trial{suffix}"
    assert write_trial_video(path, trial, size=SIZE) == path
    assert [p.name for p in tmp_path.iterdir()] == [path.name]
    frames = _read_video(path)
    # One frame per record: the reset's and each step's.
    assert len(frames) == len(trial)
    assert {f.shape for f in frames} == {(SIZE, SIZE, 3)}
    view = TopView.from_model(trial.model, trial.scale, SIZE)
    first, last = frames[0], frames[-1]
    for frame in (first, last):
        for xy in ((0.0, 10.0), (0.0, -10.0), (10.0, 0.0)):
            assert _grey(frame, xy, view) > 200, xy
        for xy in _ring(20.5, RING_ANGLES):
            assert _grey(frame, xy, view) < 80, xy

    def covered(frame: np.ndarray, pose: np.ndarray) -> float:
        """Fraction of the body's inner disk that is not white floor."""
        pixels = _disk(frame, view.pixels(pose[:2]), 1.5 * view.pixels_per_unit)
        return float((pixels.mean(axis=-1) < 200).mean())

    start, end = trial.poses[0], trial.poses[-1]
    assert covered(first, start) > 0.8
    assert covered(first, end) < 0.05
    assert covered(last, end) > 0.8


def test_single_frame_png(trial: TrialRecorder, tmp_path: Path) -> None:
    path = write_trial_frame(tmp_path / "frame.png", trial, 3, size=128)
    image = cv2.imread(str(path))
    assert image is not None and image.shape == (128, 128, 3)
    # Beyond the model's 640-pixel offscreen buffer: rendered with a private copy of the model.
    big = write_trial_frame(tmp_path / "big.png", trial, size=704, inset=False)
    assert cv2.imread(str(big)).shape == (704, 704, 3)
    assert trial.model.vis.global_.offwidth == 640


def test_trajectory_plots(trial: TrialRecorder, tmp_path: Path) -> None:
    one = plot_trajectory(tmp_path / "one.png", trial.poses, title="straight ahead")
    mirrored = trial.poses * [1.0, -1.0, -1.0] + [0.0, -3.0, 0.0]
    two = plot_trajectory(tmp_path / "two.png", [trial.poses, mirrored], labels=["a", "b"], every=3)
    for path in (one, two):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        image = cv2.imread(str(path))
        assert image is not None
        assert image.shape[0] >= 400 and image.shape[1] >= 400
        assert (image.mean(axis=-1) < 128).mean() > 0.005  # there is a drawing
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.png", "two.png"]
    # Two trajectories in two colours differ from one.
    assert not np.array_equal(cv2.imread(str(one)), cv2.imread(str(two)))


def test_bad_arguments(trial: TrialRecorder, tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"trial\.avi.*\.webm, \.mp4"):
        write_trial_video(tmp_path / "trial.avi", trial)
    with pytest.raises(ValueError, match=r"\.png, \.pdf, \.svg"):
        plot_trajectory(tmp_path / "plot.jpg", trial.poses)
    with pytest.raises(ValueError, match=r"poses must have shape \(T, 3\).*got \(5, 2\)"):
        plot_trajectory(tmp_path / "plot.png", np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"poses\[1\] must have shape \(T, 3\).*got \(4,\)"):
        plot_trajectory(tmp_path / "plot.png", [trial.poses, np.zeros(4)])
    with pytest.raises(ValueError, match=r"labels must be a sequence of 2"):
        plot_trajectory(tmp_path / "plot.png", [trial.poses, trial.poses], labels=["a"])
    with pytest.raises(ValueError, match=r"size must be an even integer >= 64, got 321"):
        write_trial_video(tmp_path / "trial.mp4", trial, size=321)
    with pytest.raises(ValueError, match=r"fps must be a positive"):
        write_trial_video(tmp_path / "trial.mp4", trial, fps=0)
    empty = TrialRecorder(trial.world)
    with pytest.raises(ValueError, match=r"no records"):
        write_trial_video(tmp_path / "trial.mp4", empty)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("existing", [False, True])
def test_failed_video_leaves_target_as_it_was(
    trial: TrialRecorder, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, existing: bool
) -> None:
    path = tmp_path / "trial.webm"
    if existing:
        path.write_bytes(b"old")
    frame, close = TrialRenderer.frame, TrialRenderer.close
    calls = {"frame": 0, "close": 0}

    def failing_frame(self: TrialRenderer, index: int) -> np.ndarray:
        calls["frame"] += 1
        if calls["frame"] == 4:  # after three frames reached the temporary file
            raise OSError("disk full")
        return frame(self, index)

    def counted_close(self: TrialRenderer) -> None:
        calls["close"] += 1
        close(self)

    monkeypatch.setattr(TrialRenderer, "frame", failing_frame)
    monkeypatch.setattr(TrialRenderer, "close", counted_close)
    with pytest.raises(OSError, match="disk full"):
        write_trial_video(path, trial, size=128)
    assert calls["close"] >= 1  # the OpenGL renderer was freed
    assert [p.name for p in tmp_path.iterdir()] == ([path.name] if existing else [])
    if existing:
        assert path.read_bytes() == b"old"


def test_writer_that_cannot_open(
    trial: TrialRecorder, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    class ClosedWriter:
        def __init__(self, *args: object) -> None:
            pass

        def isOpened(self) -> bool:  # noqa: N802 (OpenCV's name)
            return False

        def release(self) -> None:
            pass

    monkeypatch.setattr(render.cv2, "VideoWriter", ClosedWriter)
    with pytest.raises(RuntimeError, match=r"cannot open a mp4v video writer .*trial\.mp4"):
        write_trial_video(tmp_path / "trial.mp4", trial, size=128)
    assert list(tmp_path.iterdir()) == []


def test_failed_plot_leaves_no_file(
    trial: TrialRecorder, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    def failing_savefig(self: Figure, fname: object, **kwargs: object) -> None:
        Path(str(fname)).write_bytes(b"\x89PNG partial")
        raise OSError("disk full")

    monkeypatch.setattr(Figure, "savefig", failing_savefig)
    with pytest.raises(OSError, match="disk full"):
        plot_trajectory(tmp_path / "plot.png", trial.poses)
    assert list(tmp_path.iterdir()) == []
