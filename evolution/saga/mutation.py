"""Point mutation of bit-string chromosomes: each bit flips independently."""

from __future__ import annotations

import numpy as np

# Of the order of one bit flip per genotype per generation (the Sussex habit for SAGA), so that
# mutation stays gentle as genotypes grow.
FLIPS_PER_GENOTYPE = 1.0


def per_genotype_rate(length: int, flips_per_genotype: float = FLIPS_PER_GENOTYPE) -> float:
    """Per-bit flip probability that flips ``flips_per_genotype`` bits on average.

    Args:
      length: bits in the genotype (or in the chromosome being mutated), >= 0.
      flips_per_genotype: mean flips wanted per genotype, >= 0.

    Returns:
      ``flips_per_genotype / length``, capped at 1; 0 for an empty genotype.
    """
    if length < 0:
        raise ValueError(f"length must be >= 0, got {length}")
    if flips_per_genotype < 0:
        raise ValueError(f"flips_per_genotype must be >= 0, got {flips_per_genotype}")
    if length == 0:
        return 0.0
    return min(1.0, flips_per_genotype / length)


def mutate_bits(bits: np.ndarray, rng: np.random.Generator, *, rate: float) -> np.ndarray:
    """Flip each bit independently with probability ``rate``.

    Args:
      bits: (L,) 0/1 values; left unchanged.
      rng: the only source of randomness.
      rate: per-bit flip probability in [0, 1] (see ``per_genotype_rate``).

    Returns:
      A new (L,) uint8 array.
    """
    bits = np.asarray(bits)
    if bits.ndim != 1:
        raise ValueError(f"bits must be a 1-D bit string, got shape {bits.shape}")
    if not 0.0 <= rate <= 1.0:
        raise ValueError(f"rate must be in [0, 1], got {rate}")
    flips = rng.random(bits.shape) < rate
    return bits.astype(np.uint8) ^ flips.astype(np.uint8)
