"""The two-chromosome genotype and how it decodes into eyes and a network.

**Eye chromosome** (fixed, 16 bits): two 8-bit Gray-coded fields, the mounting angle then the
acceptance angle of the mirrored photoreceptor pair, each mapped linearly onto its range
(``MOUNT_RANGE`` = [0, pi], ``ACCEPT_RANGE`` = [pi/36, pi/2]); Gray code so that one bit flip
moves an angle by one step more often than by many.

**Network chromosome** (variable length): read as 8-bit codons (a trailing partial codon is
junk). A codon is one of

- 224-255, a *unit marker*: what follows belongs to the next unit. The k-th marker opens unit k:
  units 0-7 are the inputs, 8-11 the outputs, 12 onward hidden units, so a chromosome with
  12 + h markers has h hidden units (fewer than 12 markers: the remaining fixed units exist, with
  no outgoing links);
- 0-191, a *link* from the current unit: bits 0-1 the kind (inhibitory when both are set, so a
  quarter of the links: one inhibitory input vetoes a unit outright, so they are the stronger
  kind), the bits above an offset in [-8, 7], target = (unit + offset) mod (number of units).
  Addresses are relative, so a run of unit genes moved by an unequal crossover keeps its wiring;
- 192-223, or any codon before the first marker: junk, neutral.

Every bit string of any length decodes to a well-formed network: every address is valid by
construction and the 12 input and output units always exist.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sagabot.evolution.controller.network import FIRST_HIDDEN, Network
from sagabot.hal.api import ACCEPT_RANGE, MOUNT_RANGE

EYE_BITS = 16
FIELD_BITS = 8
CODON_BITS = 8
MARKER_MIN = 224
JUNK_MIN = 192
OFFSET_SPAN = 16
KIND_BITS = 2
#: Generation 0: about 1000 network bits, one or two hidden units, and this share of the codons
#: junk rather than links: about 17 links in all. Denser random networks veto and saturate their
#: outputs, and evolution finds nothing to select among them (the share is the configuration's
#: ``genotype.initial_junk``; ``sagabot reproduce --ablations`` undoes it: with about 50 links,
#: 1 of 8 populations reaches fitness 50 by generation 60, against 7 of 8 with about 17).
INITIAL_BITS = 1000
INITIAL_HIDDEN = (1, 2)
INITIAL_JUNK = 0.85


@dataclasses.dataclass(frozen=True)
class Eyes:
    """Decoded eye settings, radians."""

    mount: float
    accept: float


@dataclasses.dataclass(frozen=True, eq=False)
class Genotype:
    """Bits of both chromosomes, as (16,) and (L,) uint8 arrays of 0 and 1."""

    eyes: np.ndarray
    network: np.ndarray

    def __post_init__(self) -> None:
        eyes = _as_bits("eyes", self.eyes)
        if eyes.shape != (EYE_BITS,):
            raise ValueError(f"eyes must have {EYE_BITS} bits, got {eyes.size}")
        object.__setattr__(self, "eyes", eyes)
        object.__setattr__(self, "network", _as_bits("network", self.network))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Genotype):
            return NotImplemented
        return np.array_equal(self.eyes, other.eyes) and np.array_equal(self.network, other.network)

    __hash__ = None  # type: ignore[assignment]

    def __len__(self) -> int:
        """Length of the network chromosome, bits."""
        return int(self.network.size)

    def to_dict(self) -> dict[str, str]:
        """Plain data: both chromosomes as strings of '0' and '1'."""
        return {"eyes": _bit_string(self.eyes), "network": _bit_string(self.network)}

    @classmethod
    def from_dict(cls, data: dict[str, str]) -> Genotype:
        return cls(
            eyes=_parse_bits("eyes", data["eyes"]), network=_parse_bits("network", data["network"])
        )


def _as_bits(name: str, value: object) -> np.ndarray:
    bits = np.asarray(value)
    if bits.ndim != 1 or (bits.size and not np.isin(bits, (0, 1)).all()):
        raise ValueError(f"{name} must be a 1-D array of 0 and 1 bits")
    return bits.astype(np.uint8)


def _bit_string(bits: np.ndarray) -> str:
    return (bits + ord("0")).astype(np.uint8).tobytes().decode("ascii")


def _parse_bits(name: str, text: str) -> np.ndarray:
    if not isinstance(text, str) or set(text) - {"0", "1"}:
        raise ValueError(f"{name} must be a string of '0' and '1', got {str(text)[:40]!r}")
    return np.frombuffer(text.encode("ascii"), dtype=np.uint8) - ord("0")


def _gray_decode(bits: np.ndarray) -> int:
    value = 0
    for bit in bits:  # 8 bits: the reflected-binary prefix XOR
        value = (value << 1) | (int(bit) ^ (value & 1))
    return value


def decode_eyes(bits: np.ndarray, max_accept: float = ACCEPT_RANGE[1]) -> Eyes:
    """The 16-bit eye chromosome's mounting and acceptance angles: each field mapped linearly
    onto its range, the acceptance angle's from ACCEPT_RANGE's low end up to ``max_accept``
    (radians; the paper's pi/2 unless an experiment bounds it)."""
    top = 2**FIELD_BITS - 1
    fields = [_gray_decode(bits[i : i + FIELD_BITS]) / top for i in (0, FIELD_BITS)]
    mount = MOUNT_RANGE[0] + fields[0] * (MOUNT_RANGE[1] - MOUNT_RANGE[0])
    accept = ACCEPT_RANGE[0] + fields[1] * (max_accept - ACCEPT_RANGE[0])
    return Eyes(mount=float(mount), accept=float(accept))


def codons(bits: np.ndarray) -> np.ndarray:
    """The whole 8-bit codons of a network chromosome, most significant bit first."""
    whole = bits[: bits.size - bits.size % CODON_BITS].reshape(-1, CODON_BITS)
    return np.packbits(whole, axis=1)[:, 0] if whole.size else np.zeros(0, np.uint8)


def decode_network(bits: np.ndarray) -> Network:
    """The network a chromosome of any length codes for."""
    c = codons(bits).astype(np.int64)
    marker = c >= MARKER_MIN
    unit = np.cumsum(marker) - 1  # the unit each codon belongs to; -1 before the first marker
    n_units = max(FIRST_HIDDEN, int(marker.sum()))
    link = (c < JUNK_MIN) & (unit >= 0)
    source = unit[link]
    offset = (c[link] >> KIND_BITS) % OFFSET_SPAN - OFFSET_SPAN // 2
    inhibitory = (c[link] & 3) == 3
    links = np.column_stack([source, (source + offset) % n_units, inhibitory])
    return Network(n_hidden=n_units - FIRST_HIDDEN, links=links)


def decode(genotype: Genotype, max_accept: float = ACCEPT_RANGE[1]) -> tuple[Eyes, Network]:
    """Eyes and network of a genotype (its acceptance angle at most ``max_accept``)."""
    return decode_eyes(genotype.eyes, max_accept), decode_network(genotype.network)


def random_genotype(
    rng: np.random.Generator, *, bits: int = INITIAL_BITS, junk: float = INITIAL_JUNK
) -> Genotype:
    """A generation-0 genotype: random eyes, and a network chromosome of about ``bits`` bits
    whose network is well formed with one or two hidden units; each codon other than the unit
    markers is junk with probability ``junk``, else a random link."""
    if not 0.0 <= junk < 1.0:
        raise ValueError(f"junk must be a share in [0, 1), got {junk}")
    n_codons = max(1, math.ceil(bits / CODON_BITS))
    n_units = FIRST_HIDDEN + int(rng.integers(INITIAL_HIDDEN[0], INITIAL_HIDDEN[1] + 1))
    if n_codons < n_units:
        raise ValueError(f"bits must be at least {n_units * CODON_BITS}, got {bits}")
    body = np.where(
        rng.random(n_codons) < junk,
        rng.integers(JUNK_MIN, MARKER_MIN, n_codons),
        rng.integers(0, JUNK_MIN, n_codons),
    )
    # Markers: one at the start, the rest at distinct random places after it.
    places = np.concatenate([[0], 1 + rng.choice(n_codons - 1, n_units - 1, replace=False)])
    body[places] = rng.integers(MARKER_MIN, 256, n_units)
    network = np.unpackbits(body.astype(np.uint8))
    return Genotype(eyes=rng.integers(0, 2, EYE_BITS, dtype=np.uint8), network=network)
