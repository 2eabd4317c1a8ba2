"""A controller of N robots, as the one trial loop (``sagabot.evolution.trial``) runs it: the
photoreceptors' mounting and acceptance angles of each robot, and a function from the sensors to
the wheel commands; for evolved networks also every unit's activity, and the units' names.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from sagabot.evolution.controller import handwritten
from sagabot.evolution.controller.genotype import Eyes, Genotype, decode
from sagabot.evolution.controller.network import (
    N_INPUTS,
    N_TACTILE,
    Network,
    NetworkBatch,
    NetworkParams,
    unit_names,
)
from sagabot.hal.api import Sensors
from sagabot.model.params import ACCEPT_RANGE


@dataclasses.dataclass
class Controller:
    """N robots' controller.

    Attributes:
      act: sensors -> (N, 2) wheel commands in [-1, 1].
      eyes: (mount, accept), each (N,) radians; None leaves the backend's eyes as they are.
      networks: the networks behind ``act`` where it is an evolved controller; their
        ``activity`` is every unit's output after the last step.
      units: the number of units of every robot's network where all have the same (one
        genotype's trials): the activity's columns; 0 records no activity.
      split: makes the controller of robots start..stop-1 on their own, where each robot's
        commands depend only on its own sensors and past; None where they may not.
    """

    act: Callable[[Sensors], np.ndarray]
    eyes: tuple[np.ndarray, np.ndarray] | None = None
    networks: NetworkBatch | None = None
    units: int = 0
    split: Callable[[int, int], Controller] | None = None

    def __call__(self, sensors: Sensors) -> np.ndarray:
        return self.act(sensors)

    def part(self, start: int, stop: int) -> Controller | None:
        """The controller of robots ``start``..``stop - 1`` on their own, its networks silent
        (as after their reset), eyes left as they are; None where this one cannot be split."""
        return None if self.split is None else self.split(start, stop)

    @property
    def unit_names(self) -> tuple[str, ...]:
        """The names of the units whose activity a trace records (none for a plain function)."""
        return unit_names(self.units) if self.units else ()

    def activity(self) -> np.ndarray | None:
        """(N, units) every unit's excitatory output after the last step, or None."""
        if self.networks is None or not self.units:
            return None
        return self.networks.activity[:, : self.units].copy()


def evolved(
    genotypes: Sequence[Genotype],
    keys: np.ndarray,
    params: NetworkParams | None = None,
    *,
    trials: int = 1,
    max_accept: float = ACCEPT_RANGE[1],
) -> Controller:
    """The controllers of N = len(genotypes) x ``trials`` robots: robot p * trials + t runs
    genotype p (its trial t), the networks' noise keyed by ``keys`` (N,); the eyes' acceptance
    angles at most ``max_accept``."""
    decoded = [decode(g, max_accept) for g in genotypes]
    return from_networks(
        [eyes for eyes, _ in decoded], [net for _, net in decoded], keys, params, trials=trials
    )


def from_networks(
    eyes: Sequence[Eyes],
    networks: Sequence[Network],
    keys: np.ndarray,
    params: NetworkParams | None = None,
    *,
    trials: int = 1,
    silenced: np.ndarray | None = None,
) -> Controller:
    """The controllers of N = len(networks) x ``trials`` robots: robot p * trials + t runs
    network p with eyes p (its trial t), the networks' noise keyed by ``keys`` (N,).

    ``silenced`` (len(networks), 8) bool: the sensors of each network's input units read as 0
    whatever they sense (a lesion of the paper's 6 tactile inputs, then the 2 photoreceptors);
    the units themselves still take their incoming links and their noise.
    """
    if len(eyes) != len(networks):
        raise ValueError(f"{len(eyes)} eye settings for {len(networks)} networks")
    mount = np.repeat([e.mount for e in eyes], trials).astype(np.float64)
    accept = np.repeat([e.accept for e in eyes], trials).astype(np.float64)
    batch = NetworkBatch([net for net in networks for _ in range(trials)], keys, params)
    live = None
    if silenced is not None:
        live = ~np.repeat(np.asarray(silenced, dtype=bool), trials, axis=0)
        if live.shape != (batch.n, N_INPUTS):
            raise ValueError(f"silenced must have shape ({len(networks)}, {N_INPUTS})")
    same = len(set(batch.n_units.tolist())) == 1
    units = int(batch.n_units[0]) if same and batch.n else 0
    return dataclasses.replace(_networked(batch, live, units), eyes=(mount, accept))


def _networked(batch: NetworkBatch, live: np.ndarray | None, units: int) -> Controller:
    """The controller of the batch's robots, each input unit's sensor read only where ``live``
    (R, 8) is true (all: None), and ``units`` columns of activity."""
    if live is None:

        def act(sensors: Sensors) -> np.ndarray:
            return batch.step(sensors.tactile, sensors.photo)
    else:
        tactile_live, photo_live = live[:, :N_TACTILE], live[:, N_TACTILE:]

        def act(sensors: Sensors) -> np.ndarray:
            return batch.step(sensors.tactile * tactile_live, sensors.photo * photo_live)

    def split(start: int, stop: int) -> Controller:
        part = None if live is None else live[start:stop]
        return _networked(batch.part(start, stop), part, units)

    return Controller(act=act, networks=batch, units=units, split=split)


def hand_written(n: int) -> Controller:
    """The hand-written Braitenberg controller of N robots, with its own eyes."""
    return Controller(
        act=handwritten.braitenberg,
        eyes=(np.full(n, handwritten.MOUNT), np.full(n, handwritten.ACCEPT)),
        split=lambda _start, _stop: Controller(act=handwritten.braitenberg),
    )
