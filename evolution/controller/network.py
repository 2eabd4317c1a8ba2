"""The paper's controller networks, and a population of them stepped together.

Units pass activity in [0, 1] along links; every link has a weight and a propagation delay in
network time-slices. A unit has two channels:

- excitatory output = a compressive function (tanh) of the sum of its delayed, weighted
  excitatory inputs (plus its sensor value, for an input unit), plus zero-mean uniform noise,
  clipped to [0, 1]; disabled for the slice (0) if its inhibitory input exceeds the veto
  threshold (by default: any inhibitory input at all);
- inhibitory output = a step function of the same excitatory sum, unaffected by inhibition.

A link is excitatory (it carries its source's excitatory output) or inhibitory (it carries the
source's inhibitory output). Units 0-5 are the tactile inputs in the paper's order, 6-7 the left
and right photoreceptors, 8-11 the outputs (left wheel = unit 8 - unit 9, right wheel = unit 10 -
unit 11), 12 onward the hidden units. Input units may receive links too.

``NetworkBatch`` steps N differently sized networks at once (N = population x trials): links
are padded to the longest network and masked, so one time-slice is a handful of numpy calls for
all N, with no Python loop over networks. Noise is counter-based per robot
(``sagabot.model.noise``), so a network behaves the same in any batch.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence

import numpy as np

from sagabot.files.config import is_int, is_number
from sagabot.hal.api import TACTILE_ORDER
from sagabot.model import noise

N_TACTILE = 6
N_PHOTO = 2
N_INPUTS = N_TACTILE + N_PHOTO
N_OUTPUTS = 4
#: Index of the first output unit and of the first hidden unit.
FIRST_OUTPUT = N_INPUTS
FIRST_HIDDEN = N_INPUTS + N_OUTPUTS
EXCITATORY = 0
INHIBITORY = 1
#: The names of the fixed units, in unit order: the paper's tactile inputs, the left and right
#: photoreceptors, and the outputs in their motor pairs (left wheel = L+ - L-). Hidden units are
#: H12, H13, ... (``unit_names``).
UNIT_NAMES = (*TACTILE_ORDER, "PL", "PR", "L+", "L-", "R+", "R-")


def unit_names(n_units: int) -> tuple[str, ...]:
    """The names of a network's first ``n_units`` units."""
    hidden = tuple(f"H{u}" for u in range(FIRST_HIDDEN, n_units))
    return (*UNIT_NAMES, *hidden)[:n_units]


@dataclasses.dataclass(frozen=True)
class NetworkParams:
    """The constants every unit and link shares (the paper fixed them; none is evolved)."""

    excitatory_weight: float = 2.0
    """Gain of an excitatory link. Above 1 so that a short chain from a photoreceptor (whose
    levels sit around 0.25) can drive a wheel near full speed; with 1 it drives it at a quarter of
    full speed (``sagabot reproduce --ablations``: at gain 1, none of 8 populations is
    near-optimal after 60 generations)."""
    inhibitory_weight: float = 1.0
    """Attenuation of an inhibitory link."""
    delay: int = 1
    """Propagation delay of every link, in time-slices (>= 1: a loop needs a delay to be a
    dynamical system rather than an equation)."""
    noise: float = 0.05
    """Half-width of the uniform noise added to each excitatory output."""
    veto_threshold: float = 0.0
    """Inhibitory input above this vetoes the excitatory output (the paper: any)."""
    inhibit_threshold: float = 0.5
    """The inhibitory output is 1 when the excitatory sum exceeds this, else 0."""
    slices_per_step: int = 4
    """Network time-slices per control timestep of the robot."""

    def __post_init__(self) -> None:
        for name in ("excitatory_weight", "inhibitory_weight", "noise", "inhibit_threshold"):
            value = getattr(self, name)
            if not is_number(value) or value < 0:
                raise ValueError(f"NetworkParams.{name} must be a number >= 0, got {value!r}")
        if not is_number(self.veto_threshold) or self.veto_threshold < 0:
            raise ValueError(
                "NetworkParams.veto_threshold must be a number >= 0 (below 0 every unit is "
                f"always vetoed), got {self.veto_threshold!r}"
            )
        for name in ("delay", "slices_per_step"):
            value = getattr(self, name)
            if not is_int(value) or value < 1:
                raise ValueError(f"NetworkParams.{name} must be an integer >= 1, got {value!r}")


@dataclasses.dataclass(frozen=True)
class Network:
    """One controller: its hidden units and its links.

    Attributes:
      n_hidden: number of hidden units (unit ids FIRST_HIDDEN ...).
      links: (L, 3) int64 rows (source, target, kind), kind EXCITATORY or INHIBITORY.
    """

    n_hidden: int
    links: np.ndarray

    def __post_init__(self) -> None:
        links = np.asarray(self.links, dtype=np.int64).reshape(-1, 3)
        object.__setattr__(self, "links", links)
        if self.n_hidden < 0:
            raise ValueError(f"n_hidden must be >= 0, got {self.n_hidden}")
        if links.size and (links[:, :2].min() < 0 or links[:, :2].max() >= self.n_units):
            raise ValueError(f"links must join units 0..{self.n_units - 1}")
        if links.size and not np.isin(links[:, 2], (EXCITATORY, INHIBITORY)).all():
            raise ValueError("link kinds must be EXCITATORY (0) or INHIBITORY (1)")

    @property
    def n_units(self) -> int:
        return FIRST_HIDDEN + self.n_hidden

    def to_dict(self) -> dict[str, object]:
        """Plain data: ``{"n_hidden": int, "links": [[source, target, kind], ...]}``."""
        return {"n_hidden": int(self.n_hidden), "links": self.links.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> Network:
        return cls(n_hidden=int(data["n_hidden"]), links=np.array(data["links"], dtype=np.int64))

    def without_links(self, indices: Sequence[int]) -> Network:
        """This network with the links at ``indices`` removed (the units stay)."""
        keep = np.ones(len(self.links), dtype=bool)
        keep[list(indices)] = False
        return Network(self.n_hidden, self.links[keep])

    def compact(self) -> tuple[Network, dict[int, int]]:
        """This network without its hidden units that no link touches, the others renumbered in
        order; and the map from each kept unit's old number to its new one."""
        touched = set(self.links[:, :2].ravel().tolist())
        kept = [u for u in range(self.n_units) if u < FIRST_HIDDEN or u in touched]
        renumber = {old: new for new, old in enumerate(kept)}
        links = np.array(
            [[renumber[s], renumber[d], k] for s, d, k in self.links.tolist()], dtype=np.int64
        )
        return Network(len(kept) - FIRST_HIDDEN, links.reshape(-1, 3)), renumber

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Network):
            return NotImplemented
        return self.n_hidden == other.n_hidden and np.array_equal(self.links, other.links)

    __hash__ = None  # type: ignore[assignment]


def motors_from_outputs(outputs: np.ndarray) -> np.ndarray:
    """(N, 2) wheel commands in [-1, 1] from (N, 4) output activities: pairs differenced."""
    return np.column_stack([outputs[:, 0] - outputs[:, 1], outputs[:, 2] - outputs[:, 3]])


class NetworkBatch:
    """N networks stepped together, one robot each.

    Args:
      networks: N networks (the same object may repeat: one per trial of an individual).
      keys: (N,) uint64 noise keys, one per robot (``sagabot.model.noise.robot_keys``).
      params: the shared constants.
    """

    def __init__(
        self,
        networks: Sequence[Network],
        keys: np.ndarray,
        params: NetworkParams | None = None,
    ) -> None:
        self.params = NetworkParams() if params is None else params
        self.n = len(networks)
        keys = np.asarray(keys, dtype=np.uint64)
        if keys.shape != (self.n,):
            raise ValueError(f"keys must have shape ({self.n},), got {keys.shape}")
        self.keys = keys
        self.n_units = np.array([net.n_units for net in networks], dtype=np.int64)
        self.width = int(self.n_units.max()) if self.n else FIRST_HIDDEN
        n_links = np.array([len(net.links) for net in networks], dtype=np.int64)
        width_links = max(1, int(n_links.max()) if self.n else 1)
        links = np.zeros((self.n, width_links, 3), dtype=np.int64)
        mask = np.zeros((self.n, width_links), dtype=bool)
        for i, net in enumerate(networks):  # once per generation, not per time-slice
            links[i, : len(net.links)] = net.links
            mask[i, : len(net.links)] = True
        p = self.params
        source, target, kind = links[:, :, 0], links[:, :, 1], links[:, :, 2]
        # The state of a time-slice is (N, 2 * width): every unit's excitatory output, then its
        # inhibitory output. An excitatory link carries its source's first, an inhibitory link
        # its source's second, into its target's excitatory sum or inhibitory input: one
        # gather and one bincount over the whole batch, on flat indices row * 2 * width + unit.
        inhibitory = kind == INHIBITORY
        channel = np.where(inhibitory, self.width, 0)
        row = np.arange(self.n)[:, None] * 2 * self.width
        self._gather = (row + channel + source).ravel()
        self._target = (row + channel + target).ravel()
        self._weight = np.where(
            mask, np.where(inhibitory, p.inhibitory_weight, p.excitatory_weight), 0.0
        ).ravel()
        self._links = width_links
        self._real_units = np.arange(self.width)[None, :] < self.n_units[:, None]
        self._history = p.delay + 1
        self.reset()

    def part(self, start: int, stop: int) -> NetworkBatch:
        """Networks ``start``..``stop - 1`` as a batch of their own, silent (as after
        ``reset``); each steps exactly as it does in this batch."""
        part = copy.copy(self)
        part.n = stop - start
        part.keys = self.keys[start:stop]
        part.n_units = self.n_units[start:stop]
        links = slice(start * self._links, stop * self._links)
        shift = start * 2 * self.width
        part._gather = self._gather[links] - shift
        part._target = self._target[links] - shift
        part._weight = self._weight[links]
        part._real_units = self._real_units[start:stop]
        part.reset()
        return part

    def reset(self) -> None:
        """Silence every unit (no activity in flight) and restart the noise counter."""
        self._state = np.zeros((self._history, self.n, 2 * self.width))
        self.slice = 0

    @property
    def activity(self) -> np.ndarray:
        """(N, width) every unit's excitatory output at the last time-slice (padding: 0)."""
        return self._state[(self.slice - 1) % self._history, :, : self.width]

    def step(self, tactile: np.ndarray, photo: np.ndarray) -> np.ndarray:
        """Run one control timestep's time-slices on (N, 6) tactile and (N, 2) photo inputs;
        return (N, 2) wheel commands in [-1, 1]."""
        inputs = np.concatenate([tactile, photo], axis=1).astype(np.float64)
        slices = self.params.slices_per_step
        counters = self.slice + np.arange(slices, dtype=np.uint64)[:, None]
        jitter = self.params.noise * noise.uniform(self.keys, counters, self.width)
        for k in range(slices):
            self._tick(inputs, jitter[k])
        return motors_from_outputs(self.activity[:, FIRST_OUTPUT:FIRST_HIDDEN])

    def tick(self, inputs: np.ndarray) -> np.ndarray:
        """Run one time-slice with (N, 8) input-unit drives; return the (N, width) activity."""
        jitter = self.params.noise * noise.uniform(self.keys, self.slice, self.width)
        return self._tick(inputs, jitter)

    def _tick(self, inputs: np.ndarray, jitter: np.ndarray) -> np.ndarray:
        p, n, width = self.params, self.n, self.width
        past = self._state[(self.slice - p.delay) % self._history].ravel()
        carried = past.take(self._gather) * self._weight
        summed = np.bincount(self._target, carried, n * 2 * width).reshape(n, 2 * width)
        total, veto = summed[:, :width], summed[:, width:]
        total[:, :N_INPUTS] += inputs
        excite = np.clip(np.tanh(total) + jitter, 0.0, 1.0)
        excite[(veto > p.veto_threshold) | ~self._real_units] = 0.0
        now = self._state[self.slice % self._history]
        now[:, :width] = excite
        now[:, width:] = (total > p.inhibit_threshold) & self._real_units
        self.slice += 1
        return excite
