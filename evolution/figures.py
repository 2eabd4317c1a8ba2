"""Every figure of sagabot, in one style: trajectories as in the paper's Figure 1, unit activity
as in its Figure 4, a transfer's two trajectories and their distance, and a run's fitness and
genotype length per generation.

Each is drawn on its own matplotlib Figure (pyplot's global state is never touched) and saved
atomically at ``DPI``.
"""

from __future__ import annotations

import os
import textwrap
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from matplotlib.ticker import MaxNLocator

from sagabot.evolution.controller.network import unit_names
from sagabot.evolution.saga.generation import GenerationStats
from sagabot.files.atomic import atomic_path
from sagabot.model.params import ARENA_RADIUS, ROBOT_RADIUS
from sagabot.model.render import check_poses, check_positive, check_suffix

#: Dots per inch of every figure.
DPI = 110
#: Suffixes a figure may be written as (matplotlib picks the format from the suffix).
SUFFIXES = (".png", ".pdf", ".svg")
#: Sizes, inches: a run's curves, one arena (the paper's Figure 1), an arena beside a curve, and
#: a transfer's arena alone (no simulator to compare with).
CURVE_SIZE = (7.0, 4.0)
#: The sampling geometry's figure: a curve's axes with its key beside them.
GEOMETRY_SIZE = (9.5, 4.5)
TRAJECTORY_SIZE = 6.0
TRANSFER_SIZE = (11.0, 5.0)
TRANSFER_ALONE_SIZE = (5.5, 5.0)
#: Activity figure: inches per row (one per signal) and for the axes' labels.
ACTIVITY_WIDTH = 8.0
ACTIVITY_ROW = 0.55
ACTIVITY_MARGIN = 1.0
#: The field's arrows, as a fraction of each rφ axis.
FIELD_ARROW = 0.03
#: One rφ panel, inches, and the colour of the (r, φ) no pose reaches.
RPHI_PANEL = (6.5, 4.5)
UNREACHABLE = "#d9c9a8"
#: Trajectory arrows (the robot, every few timesteps): shaft width as a fraction of the axes.
ARROW_WIDTH = 0.004
_ARROW_STYLE = {
    "angles": "xy",
    "scale_units": "xy",
    "scale": 1.0,
    "headwidth": 3.5,
    "headlength": 4.0,
    "headaxislength": 3.5,
}
#: Plot limits beyond the arena, arena units.
PAD = 2.0
#: A transfer's robot is drawn as an arrow every this many control timesteps.
TRANSFER_ARROW_EVERY = 5
#: Characters per line of a long title.
TITLE_WIDTH = 70


def _save(figure: Figure, path: str | os.PathLike[str]) -> Path:
    """Write ``figure`` to ``path`` (its suffix one of SUFFIXES) atomically, at DPI."""
    path = Path(path)
    fmt = check_suffix(path, SUFFIXES, "plot")[1:]
    FigureCanvasAgg(figure)
    with atomic_path(path) as tmp:
        figure.savefig(tmp, format=fmt, dpi=DPI)
    return path


def plot_trajectory(
    path: str | os.PathLike[str],
    poses: np.ndarray | Sequence[np.ndarray],
    *,
    arena_radius: float = ARENA_RADIUS,
    robot_diameter: float = 2 * ROBOT_RADIUS,
    title: str | None = None,
    every: int = 1,
    labels: Sequence[str] | None = None,
) -> Path:
    """Plot trajectories in the style of the paper's Figure 1 and save the figure.

    At every ``every``-th timestep (and the last) the robot is an arrow whose shaft midpoint is
    its centre, whose length is its diameter and whose tip is its front. The start is an open
    circle, the end a filled square. Axes are arena units with equal aspect.

    Args:
      path: the image file: ``.png``, ``.pdf`` or ``.svg``.
      poses: (T, 3) x, y, heading of one trajectory, or a sequence of such arrays (or a
        (K, T, 3) array), each drawn in its own colour.
      arena_radius: radius of the arena circle, arena units.
      robot_diameter: length of each arrow, arena units.
      title: the figure's title.
      every: draw an arrow every this many timesteps.
      labels: one legend label per trajectory.

    Returns:
      ``path`` as a Path.
    """
    path = Path(path)
    check_suffix(path, SUFFIXES, "plot")
    if isinstance(poses, np.ndarray) and poses.ndim == 3:
        poses = list(poses)
    if isinstance(poses, np.ndarray) or (
        isinstance(poses, Sequence) and poses and np.ndim(poses[0]) == 1
    ):
        trajectories = [check_poses("poses", poses)]
    elif isinstance(poses, Sequence) and len(poses) > 0:
        trajectories = [check_poses(f"poses[{k}]", p) for k, p in enumerate(poses)]
    else:
        raise ValueError(
            f"poses must be a (T, 3) array or a non-empty sequence of them, got {poses!r}"
        )
    arena_radius = check_positive("arena_radius", arena_radius)
    robot_diameter = check_positive("robot_diameter", robot_diameter)
    if isinstance(every, bool) or not isinstance(every, int | np.integer) or every < 1:
        raise ValueError(f"every must be an integer >= 1, got {every!r}")
    if labels is not None and (isinstance(labels, str) or len(labels) != len(trajectories)):
        raise ValueError(
            f"labels must be a sequence of {len(trajectories)} strings (one per trajectory), "
            f"got {labels!r}"
        )
    if title is not None and not isinstance(title, str):
        raise ValueError(f"title must be a string or None, got {title!r}")

    figure = Figure(figsize=(TRAJECTORY_SIZE, TRAJECTORY_SIZE), layout="constrained")
    ax = figure.add_subplot()
    draw_trajectories(
        ax,
        trajectories,
        labels=labels,
        arena_radius=arena_radius,
        robot_diameter=robot_diameter,
        every=every,
    )
    if title is not None:
        ax.set_title(title)
    return _save(figure, path)


def draw_trajectories(
    ax: Axes,
    trajectories: Sequence[np.ndarray],
    *,
    labels: Sequence[str] | None = None,
    arena_radius: float = ARENA_RADIUS,
    robot_diameter: float = 2 * ROBOT_RADIUS,
    every: int = 1,
) -> None:
    """Draw the arena and (T, 3) trajectories on ``ax`` as ``plot_trajectory`` does
    (arguments checked there)."""
    ax.add_patch(Circle((0.0, 0.0), arena_radius, fill=False, color="black", linewidth=2))
    colours = [f"C{k % 10}" for k in range(len(trajectories))]
    handles: list[Line2D] = []
    extent = arena_radius
    for k, (trajectory, colour) in enumerate(zip(trajectories, colours, strict=True)):
        steps = np.arange(0, len(trajectory), every)
        if steps[-1] != len(trajectory) - 1:
            steps = np.append(steps, len(trajectory) - 1)
        x, y, heading = trajectory[steps].T
        # pivot="mid" with xy scaling puts the arrow's midpoint on the centre, its length in units.
        dx, dy = robot_diameter * np.cos(heading), robot_diameter * np.sin(heading)
        ax.quiver(x, y, dx, dy, color=colour, pivot="mid", width=ARROW_WIDTH, **_ARROW_STYLE)
        ax.plot(*trajectory[:, :2].T, color=colour, linewidth=0.6, alpha=0.5)
        ax.plot(*trajectory[0, :2], "o", mfc="none", mec=colour, ms=9, mew=1.5)
        ax.plot(*trajectory[-1, :2], "s", color=colour, ms=7)
        label = labels[k] if labels is not None else f"trajectory {k + 1}"
        handles.append(Line2D([], [], color=colour, linewidth=2, label=str(label)))
        extent = max(extent, float(np.abs(trajectory[:, :2]).max()) + robot_diameter / 2)
    handles.append(Line2D([], [], ls="none", marker="o", mfc="none", mec="black", label="start"))
    handles.append(Line2D([], [], ls="none", marker="s", color="black", label="end"))
    if labels is None and len(trajectories) == 1:
        handles = handles[1:]
    ax.legend(handles=handles, loc="upper right", fontsize="small", framealpha=0.8)
    limit = extent + PAD
    ax.set_xlim(-limit, limit)
    ax.set_ylim(-limit, limit)
    ax.set_aspect("equal")
    ax.set_xlabel("x (arena units)")
    ax.set_ylabel("y (arena units)")


def plot_fitness(path: str | Path, histories: Sequence[Sequence[GenerationStats]]) -> Path:
    """Best (solid) and mean (dashed) fitness per generation, one colour per population."""
    figure = Figure(figsize=CURVE_SIZE)
    ax = figure.add_subplot()
    for k, history in enumerate(histories):
        generations = [h.generation for h in history]
        (line,) = ax.plot(generations, [h.best for h in history], label=f"population {k} best")
        ax.plot(generations, [h.mean for h in history], "--", color=line.get_color(), alpha=0.7)
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("fitness (worst of the trials' E)")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", title="dashed: mean", title_fontsize="small")
    figure.tight_layout()
    return _save(figure, Path(path))


def plot_lengths(path: str | Path, histories: Sequence[Sequence[GenerationStats]]) -> Path:
    """Mean network-chromosome length per generation with its min-max band, per population."""
    figure = Figure(figsize=CURVE_SIZE)
    ax = figure.add_subplot()
    for k, history in enumerate(histories):
        generations = [h.generation for h in history]
        (line,) = ax.plot(generations, [h.length_mean for h in history], label=f"population {k}")
        ax.fill_between(
            generations,
            [h.length_min for h in history],
            [h.length_max for h in history],
            color=line.get_color(),
            alpha=0.15,
        )
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_ylabel("network chromosome length (bits)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    figure.tight_layout()
    return _save(figure, Path(path))


def plot_activity(
    path: str | os.PathLike[str],
    poses: np.ndarray,
    photo: np.ndarray,
    motors: np.ndarray,
    activity: np.ndarray,
    *,
    dt: float,
) -> Path:
    """Figure 4 of the paper for one trial: poses (T+1, 3), photo (T, 2), motors (T, 2) and
    every unit's activity (T, U), against time in control timesteps."""
    t = np.arange(1, len(motors) + 1)
    speed = np.hypot(*np.diff(poses[:, :2], axis=0).T) / dt
    rows = [
        ("velocity\n(units/s)", speed, None),
        ("orientation\n(rad)", np.unwrap(poses[1:, 2]), None),
        ("left eye", photo[:, 0], (0, 1)),
        ("right eye", photo[:, 1], (0, 1)),
        ("left wheel", motors[:, 0], (-1, 1)),
        ("right wheel", motors[:, 1], (-1, 1)),
    ]
    names = unit_names(activity.shape[1])
    rows += [(f"{u} {names[u]}", activity[:, u], (0, 1)) for u in range(activity.shape[1])]
    figure = Figure(figsize=(ACTIVITY_WIDTH, ACTIVITY_ROW * len(rows) + ACTIVITY_MARGIN))
    axes = figure.subplots(len(rows), 1, sharex=True)
    for ax, (label, values, limits) in zip(axes, rows, strict=True):
        ax.plot(t, values, lw=1.0, color="black" if label[0].isdigit() else "tab:blue")
        ax.set_ylabel(label, rotation=0, ha="right", va="center", fontsize=7)
        ax.tick_params(labelsize=6)
        if limits is not None:
            ax.set_ylim(limits[0] - 0.05, limits[1] + 0.05)
        ax.margins(x=0)
    figure.align_ylabels(axes)
    axes[-1].set_xlabel("control timestep")
    figure.tight_layout(h_pad=0.1)
    return _save(figure, path)


def trajectory_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(T,) distance between two (T, 3) trajectories' positions over their common length."""
    n = min(len(a), len(b))
    return np.hypot(a[:n, 0] - b[:n, 0], a[:n, 1] - b[:n, 1])


def plot_transfer(
    path: str | os.PathLike[str],
    trajectories: dict[str, np.ndarray],
    *,
    title: str,
    dt: float,
) -> Path:
    """Both trajectories in the arena (left) and, with two, their distance over time (right)."""
    names = list(trajectories)
    figure = Figure(figsize=TRANSFER_SIZE if len(names) > 1 else TRANSFER_ALONE_SIZE)
    axes = figure.subplots(1, 2 if len(names) > 1 else 1, squeeze=False)[0]
    draw_trajectories(
        axes[0], [trajectories[k] for k in names], labels=names, every=TRANSFER_ARROW_EVERY
    )
    axes[0].set_title(textwrap.fill(title, TITLE_WIDTH), fontsize=9)
    if len(names) > 1:
        distance = trajectory_distance(trajectories[names[0]], trajectories[names[1]])
        ax = axes[1]
        ax.plot(np.arange(len(distance)) * dt, distance, color="black")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"distance {names[0]} to {names[1]} (arena units)")
        ax.set_title(
            f"distance: mean {distance.mean():.2f}, median {np.median(distance):.2f}, "
            f"max {distance.max():.2f}, final {distance[-1]:.2f}",
            fontsize=9,
        )
        ax.grid(alpha=0.3)
    figure.tight_layout()
    return _save(figure, path)


def plot_generalisation(
    path: str | os.PathLike[str],
    curves: dict[str, Sequence[dict[str, float]]],
    *,
    trained: float | None = None,
) -> Path:
    """Fitness against wall height, one colour per controller: the worst trial (solid) and the
    mean (dashed) of ``curves[label]``'s ``{wall_height, worst, mean}`` points; ``trained``
    marks the height the controllers evolved at."""
    figure = Figure(figsize=CURVE_SIZE)
    ax = figure.add_subplot()
    for label, points in curves.items():
        heights = [p["wall_height"] for p in points]
        (line,) = ax.plot(heights, [p["worst"] for p in points], marker="o", ms=3, label=label)
        ax.plot(heights, [p["mean"] for p in points], "--", color=line.get_color(), alpha=0.7)
    if trained is not None:
        ax.axvline(trained, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("wall height (arena units)")
    ax.set_ylabel("E over the trials")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    styles = [
        Line2D([], [], color="black", marker="o", ms=3, label="worst trial"),
        Line2D([], [], color="black", ls="--", alpha=0.7, label="mean"),
    ]
    handles = ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles + styles, fontsize="small")
    figure.tight_layout()
    return _save(figure, path)


def plot_generalisation_by_experiment(
    path: str | os.PathLike[str],
    curves: dict[str, dict[str, Sequence[dict[str, float]]]],
    holds: dict[str, dict[str, float | None]],
    *,
    trained: float,
    share: float,
) -> Path:
    """One panel per experiment (``curves[experiment][population]``: ``{wall_height, mean}``
    points), every population's mean E over wall heights; a dot where each holds down to
    (``holds[experiment][population]``, None: nowhere), ``trained`` marked."""
    n = len(curves)
    columns = min(n, 2)
    rows = -(-n // columns)
    figure = Figure(figsize=(CURVE_SIZE[0] * columns * 0.75, CURVE_SIZE[1] * rows), dpi=DPI)
    axes = np.atleast_1d(figure.subplots(rows, columns, squeeze=False, sharey=True)).ravel()
    for ax, (experiment, populations) in zip(axes, curves.items(), strict=False):
        for k, (label, points) in enumerate(populations.items()):
            heights = [p["wall_height"] for p in points]
            means = [p["mean"] for p in points]
            (line,) = ax.plot(heights, means, lw=1.2, color=f"C{k % 10}", label=label)
            lowest = holds[experiment].get(label)
            if lowest is not None:
                ax.plot(lowest, means[heights.index(lowest)], "o", ms=5, color=line.get_color())
        ax.axvline(trained, color="grey", lw=0.8, ls=":")
        ax.set_title(experiment, fontsize=10)
        ax.set_xlabel("wall height (arena units)")
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in axes[n:]:
        ax.set_visible(False)
    for ax in axes[::columns]:
        ax.set_ylabel("mean E over the fresh trials")
    axes[0].legend(fontsize="x-small", ncols=2, title="population", title_fontsize="x-small")
    figure.suptitle(
        f"dots: the lowest height each holds down to (every height above at least {share:.0%} "
        f"of its mean at {trained:g}); dotted: the height evolved at",
        fontsize=9,
    )
    figure.tight_layout()
    return _save(figure, path)


def plot_sampling_geometry(
    path: str | os.PathLike[str],
    limits: dict[str, tuple[np.ndarray, np.ndarray]],
    bests: dict[str, list[tuple[float, float | None]]],
    *,
    heights: tuple[float, float] = (5.0, 15.0),
) -> Path:
    """Each best's ``holds_down_to`` against its acceptance angle (``bests[set]``: (degrees,
    height or None) pairs, one colour a set, None drawn above every height as "none"; the axis
    runs over ``heights``, or up to the highest held),
    beside the geometry: ``limits[label]`` = (angles, heights), the heights down to which a
    sample row meets the wall from the arena's centre."""
    figure = Figure(figsize=GEOMETRY_SIZE, dpi=DPI)
    ax = figure.add_subplot()
    for k, (label, (angles, down_to)) in enumerate(limits.items()):
        ax.plot(angles, down_to, color="black", lw=1.5, ls=("-", "--", ":")[k % 3], label=label)
    held = [h for points in bests.values() for _, h in points if h is not None]
    top = max([heights[1], *held])
    none = top + 1.0
    markers = "osD^vP*X"
    for k, (name, points) in enumerate(bests.items()):
        x = [a for a, _ in points]
        y = [none if h is None else h for _, h in points]
        ax.scatter(
            x,
            y,
            s=22,
            marker=markers[k % len(markers)],
            color=f"C{k % 10}",
            alpha=0.8,
            label=name,
            zorder=3,
        )
    ax.axhline(none - 0.5, color="grey", lw=0.6)
    ticks = np.arange(heights[0], top + 0.1, 2.5 if top <= heights[1] else 5.0)
    ax.set_yticks([*ticks, none], [*(f"{h:g}" for h in ticks), "none"])
    ax.set_ylim(heights[0] - 0.5, none + 0.5)
    ax.set_xlabel("acceptance angle a (degrees)")
    ax.set_ylabel("wall height (arena units)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.set_title(
        "each best's holds_down_to (points) against the heights where\n"
        "its sample rows leave the wall, seen from the centre (lines)",
        fontsize=9,
    )
    figure.tight_layout()
    return _save(figure, path)


def _rphi_axes(ax: Axes, r: np.ndarray, phi: np.ndarray, title: str) -> None:
    """The paper's rφ axes: φ ("angle") across, r ("distance") up."""
    ax.set_xlim(0, 2 * np.pi)
    ax.set_ylim(r[0], r[-1])
    ax.set_xticks(np.arange(5) * np.pi / 2, ["0", "π/2", "π", "3π/2", "2π"])
    ax.set_xlabel("φ, angle from the radial line to the optical axis")
    ax.set_ylabel("r, distance from the centre")
    ax.set_title(title, fontsize=9)


def _cell_edges(values: np.ndarray) -> np.ndarray:
    """The edges of the cells centred on evenly spaced ``values``."""
    step = values[1] - values[0]
    return np.append(values - step / 2, values[-1] + step / 2)


def _wrapped(phi: np.ndarray, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """φ's cell edges and ``values`` (R, Φ, ...) with the first φ column repeated at φ + 2π:
    φ is periodic, so the cells cover the whole axis from 0 to 2π (the first one straddles
    0, and its other half closes the axis at 2π)."""
    step = phi[1] - phi[0]
    edges = np.append(phi - step / 2, [phi[-1] + step / 2, phi[0] + 2 * np.pi + step / 2])
    return edges, np.concatenate([values, values[:, :1]], axis=1)


def _cells(ax: Axes, r: np.ndarray, phi: np.ndarray, values: np.ndarray, **style: object):
    """``values`` (R, Φ) as cells over (r, φ), the φ axis closed at 2π."""
    phi_edges, wrapped = _wrapped(phi, values)
    return ax.pcolormesh(phi_edges, _cell_edges(r), wrapped, **style)


def _faint(ax: Axes, r: np.ndarray, phi: np.ndarray, values: np.ndarray) -> None:
    """A photoreceptor's intensity, faint, as the background of a field or of paths."""
    _cells(ax, r, phi, values, cmap="gray", vmin=0, vmax=1, alpha=0.35)


def plot_rphi_intensity(
    path: str | os.PathLike[str],
    r: np.ndarray,
    phi: np.ndarray,
    maps: dict[str, np.ndarray],
) -> Path:
    """One panel per map (R, F) of a photoreceptor's value over its (r, φ), two to a row:
    black 0, white 1 (as the paper's Figures 9 and 10), one colour bar; tan where no pose puts
    the eye."""
    columns = min(2, len(maps))
    rows = -(-len(maps) // columns)
    size = (RPHI_PANEL[0] * columns, RPHI_PANEL[1] * rows)
    figure = Figure(figsize=size, layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax, (title, values) in zip(axes, maps.items(), strict=False):
        ax.set_facecolor(UNREACHABLE)
        mesh = _cells(ax, r, phi, values, cmap="gray", vmin=0, vmax=1)
        _rphi_axes(ax, r, phi, title)
    for ax in axes[len(maps) :]:
        ax.set_visible(False)
    figure.colorbar(mesh, ax=axes, shrink=0.6, label="photoreceptor value (0 black, 1 white)")
    return _save(figure, path)


def plot_rphi_regions(
    path: str | os.PathLike[str],
    r: np.ndarray,
    phi: np.ndarray,
    labels: np.ndarray,
    pairs: np.ndarray,
    *,
    title: str,
) -> Path:
    """The left eye's (r, φ) coloured by the (left, right) input pair seen there (Figure 11):
    the hue is the left value, the lightness the right value."""
    figure = Figure(figsize=(RPHI_PANEL[0] * 1.3, RPHI_PANEL[1]), layout="constrained")
    ax, key = figure.subplots(1, 2, width_ratios=(4, 1))
    ax.set_facecolor(UNREACHABLE)
    colours = _pair_colours(pairs)
    image = np.where(labels[..., None] >= 0, colours[np.maximum(labels, 0)], np.nan)
    phi_edges, wrapped = _wrapped(phi, image)
    r_edges = _cell_edges(r)
    extent = (phi_edges[0], phi_edges[-1], r_edges[0], r_edges[-1])  # as pcolormesh's cells
    ax.imshow(wrapped, origin="lower", aspect="auto", interpolation="nearest", extent=extent)
    _rphi_axes(ax, r, phi, f"{title}: {len(pairs)} regions")
    _pair_key(key)
    return _save(figure, path)


def _pair_key(key: Axes) -> None:
    """The regions' key: the colour of every (left, right) pair of values."""
    levels = np.linspace(0, 1, 17)
    left, right = np.meshgrid(levels, levels, indexing="xy")
    grid = _pair_colours(np.column_stack([left.ravel(), right.ravel()])).reshape(17, 17, 4)
    key.imshow(grid, origin="lower", extent=(0, 1, 0, 1), interpolation="nearest")
    key.set_box_aspect(1)
    key.set_xlabel("left eye", fontsize=7)
    key.set_ylabel("right eye", fontsize=7)
    key.set_xticks([0, 1])
    key.set_yticks([0, 1])
    key.tick_params(labelsize=6)
    key.set_title("key: the pair\nof values seen", fontsize=7)


def _pair_colours(pairs: np.ndarray) -> np.ndarray:
    """(K, 4) RGBA of each (left, right) pair: left as hue, right as value."""
    from matplotlib.colors import hsv_to_rgb

    hsv = np.column_stack([0.8 * pairs[:, 0], np.full(len(pairs), 0.75), 0.25 + 0.75 * pairs[:, 1]])
    return np.column_stack([hsv_to_rgb(hsv), np.ones(len(pairs))])


def plot_rphi_field(
    path: str | os.PathLike[str],
    r: np.ndarray,
    phi: np.ndarray,
    moves: np.ndarray,
    attractors: np.ndarray,
    background: np.ndarray,
    *,
    title: str,
    every: int = 2,
) -> Path:
    """The predicted move from each grid point as an arrow (Figure 12), on the left eye's
    intensity, attractors marked X."""
    figure = Figure(figsize=RPHI_PANEL, layout="constrained")
    ax = figure.add_subplot()
    ax.set_facecolor(UNREACHABLE)
    _faint(ax, r, phi, background)
    rr, pp = np.meshgrid(r[::every], phi[::every], indexing="ij")
    dr, dphi = moves[::every, ::every, 0], moves[::every, ::every, 1]
    # Every arrow the same length in the normalised space (r / 20, φ / 2π), drawn in data units
    # so that it points where a trajectory in the same axes goes; the colour is the speed.
    length = np.hypot(dr, dphi)
    scale = np.where(length > 0, FIELD_ARROW / np.maximum(length, 1e-12), 0.0)
    u, v = dphi * scale * 2 * np.pi, dr * scale * (r[-1] - r[0])
    arrows = {"angles": "xy", "scale_units": "xy", "scale": 1.0, "pivot": "mid"}
    quiver = ax.quiver(pp, rr, u, v, length, cmap="viridis", width=0.003, headwidth=3.0, **arrows)
    if len(attractors):
        ax.plot(attractors[:, 1], attractors[:, 0], "x", color="red", ms=12, mew=3)
    _rphi_axes(ax, r, phi, title)
    figure.colorbar(quiver, ax=ax, shrink=0.8, label="speed of the move, (r/20, φ/2π) a step")
    return _save(figure, path)


def plot_rphi_trajectories(
    path: str | os.PathLike[str],
    r: np.ndarray,
    phi: np.ndarray,
    trajectories: Sequence[np.ndarray],
    background: np.ndarray,
    attractors: np.ndarray,
    *,
    title: str,
) -> Path:
    """Simulated trials' paths in the left eye's (r, φ) (Figure 13), over its intensity; a
    path that wraps round φ is broken there."""
    figure = Figure(figsize=RPHI_PANEL, layout="constrained")
    ax = figure.add_subplot()
    ax.set_facecolor(UNREACHABLE)
    _faint(ax, r, phi, background)
    from matplotlib import colormaps
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize

    # One colour a trial from a continuous map, so that no two of many trials share one.
    norm = Normalize(0, max(len(trajectories) - 1, 1))
    cmap = colormaps["turbo"]
    for k, path_rphi in enumerate(trajectories):
        values = np.array(path_rphi, dtype=np.float64)
        jumps = np.abs(np.diff(values[:, 1])) > np.pi
        values = np.insert(values, np.flatnonzero(jumps) + 1, np.nan, axis=0)
        colour = cmap(norm(k))
        ax.plot(values[:, 1], values[:, 0], color=colour, lw=1.0)
        ax.plot(path_rphi[0, 1], path_rphi[0, 0], "o", mfc="none", mec=colour)
    if len(attractors):
        ax.plot(attractors[:, 1], attractors[:, 0], "x", color="red", ms=12, mew=3)
    _rphi_axes(ax, r, phi, title)
    figure.colorbar(ScalarMappable(norm, cmap), ax=ax, shrink=0.8, label="trial (o: its start)")
    return _save(figure, path)
