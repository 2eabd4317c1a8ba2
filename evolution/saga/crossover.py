"""Crossover of bit-string chromosomes: SAGA's unequal crossover and plain one-point crossover.

Chromosomes are 1-D uint8 arrays of 0/1. SAGA crossover (Harvey 1992) cuts parent A at random
and cuts parent B where the two halves of A line up best with the two halves of B, judged by
longest common subsequences; the children's lengths change whenever the two cuts differ.

LCS over single bits is a weak guide (two random bit strings share ~81% of their length as a
common subsequence), so the parents are compared as sequences of tokens: consecutive groups of
``token_bits`` bits. Cuts fall on token boundaries only, so genes of ``token_bits`` bits laid end
to end from bit 0 are never split, and a chunk moved by an unequal crossover keeps its alignment.
"""

from __future__ import annotations

import numpy as np

from sagabot.evolution.saga.lcs import lcs_row

TOKEN_BITS = 8
# Tokens up to this wide are packed into int64 with a marker bit above them; wider ones become
# Python ints, which compare just as well but cost more.
MAX_INT64_TOKEN_BITS = 62


def _check_bits(name: str, bits: np.ndarray) -> np.ndarray:
    bits = np.asarray(bits)
    if bits.ndim != 1:
        raise ValueError(f"{name} must be a 1-D bit string, got shape {bits.shape}")
    if bits.size and (bits.min() < 0 or bits.max() > 1):
        raise ValueError(
            f"{name} must hold only 0 and 1, got values in [{bits.min()}, {bits.max()}]"
        )
    return bits.astype(np.uint8, copy=False)


def tokenize(bits: np.ndarray, token_bits: int = TOKEN_BITS) -> np.ndarray:
    """Read a bit string as tokens of ``token_bits`` bits each, most significant bit first.

    A trailing partial token of r < ``token_bits`` bits is a token of its own. A token of w
    bits with value x is encoded as ``(1 << w) | x``: the marker bit keeps a partial token from
    ever equalling a full one (the partial ``01`` is not the full ``00000001``), while tokens of
    the same width compare by value.

    Args:
      bits: (L,) 0/1 values.
      token_bits: bits per token, >= 1.

    Returns:
      (ceil(L / token_bits),) int64 tokens (an object array of Python ints when
      ``token_bits > MAX_INT64_TOKEN_BITS``).
    """
    bits = _check_bits("bits", bits)
    if not (isinstance(token_bits, int | np.integer) and token_bits >= 1):
        raise ValueError(f"token_bits must be an integer >= 1, got {token_bits!r}")
    token_bits = int(token_bits)
    n_tokens = -(-len(bits) // token_bits)
    widths = np.full(n_tokens, token_bits, dtype=np.int64)
    if len(bits) % token_bits:
        widths[-1] = len(bits) % token_bits
    if token_bits > MAX_INT64_TOKEN_BITS:
        text = "".join(map(str, bits.tolist()))
        return np.array(
            [
                (1 << w) | int(text[s : s + w], 2)
                for s, w in zip(range(0, len(bits), token_bits), widths.tolist(), strict=True)
            ],
            dtype=object,
        )
    padded = np.zeros(n_tokens * token_bits, dtype=np.int64)
    padded[: len(bits)] = bits
    place = np.int64(1) << np.arange(token_bits - 1, -1, -1, dtype=np.int64)
    values = padded.reshape(n_tokens, token_bits) @ place
    if n_tokens:
        # The zero padding shifted a partial token's value up.
        values[-1] >>= token_bits - widths[-1]
    return values | (np.int64(1) << widths)


def saga_cut_scores(a_tokens: np.ndarray, b_tokens: np.ndarray, cut: int) -> np.ndarray:
    """How well each cut in B matches the cut ``cut`` in A.

    Args:
      a_tokens: (n,) parent A as tokens.
      b_tokens: (m,) parent B as tokens.
      cut: the cut in A, in tokens, 0..n.

    Returns:
      (m + 1,) int64 array S with S[j] = LCS(A[:cut], B[:j]) + LCS(A[cut:], B[j:]).
    """
    if not 0 <= cut <= len(a_tokens):
        raise ValueError(f"cut must be in 0..{len(a_tokens)}, got {cut}")
    forward = lcs_row(a_tokens[:cut], b_tokens)
    backward = lcs_row(a_tokens[cut:][::-1], b_tokens[::-1])[::-1]
    return forward + backward


def saga_cuts(
    a: np.ndarray,
    b: np.ndarray,
    rng: np.random.Generator,
    *,
    token_bits: int = TOKEN_BITS,
) -> tuple[int, int]:
    """Choose SAGA's cut in each parent, in bits.

    The cut in A is uniform over A's token boundaries (bit positions 0, k, 2k, ... and the end
    of A, k = ``token_bits``; ceil(len(A) / k) + 1 of them, both ends included). The cut in B is
    the token boundary j maximising LCS(A[:i], B[:j]) + LCS(A[i:], B[j:]) over tokens, ties
    broken uniformly at random. When A equals B the best cut in B is always the cut in A (any
    other loses at least one token from one of the two sums).

    Args:
      a: (La,) parent A, 0/1 values.
      b: (Lb,) parent B, 0/1 values.
      rng: the only source of randomness.
      token_bits: bits per token compared by the LCS, >= 1 (see ``tokenize``).

    Returns:
      (i, j): the cut in A, 0..La, and the cut in B, 0..Lb.
    """
    a_tokens = tokenize(a, token_bits)
    b_tokens = tokenize(b, token_bits)
    cut_a = int(rng.integers(len(a_tokens) + 1))
    scores = saga_cut_scores(a_tokens, b_tokens, cut_a)
    best = np.flatnonzero(scores == scores.max())
    cut_b = int(best[rng.integers(len(best))])
    return min(cut_a * token_bits, len(a)), min(cut_b * token_bits, len(b))


def saga_crossover(
    a: np.ndarray,
    b: np.ndarray,
    rng: np.random.Generator,
    *,
    token_bits: int = TOKEN_BITS,
) -> tuple[np.ndarray, np.ndarray]:
    """SAGA crossover of two variable-length bit strings: cut both (``saga_cuts``), swap tails.

    Args:
      a: (La,) parent A, 0/1 values.
      b: (Lb,) parent B, 0/1 values.
      rng: the only source of randomness.
      token_bits: bits per token compared by the LCS, >= 1 (see ``tokenize``).

    Returns:
      Two new uint8 arrays, A[:i] + B[j:] and B[:j] + A[i:], whose lengths add up to La + Lb;
      identical parents give children identical to them.
    """
    a = _check_bits("a", a)
    b = _check_bits("b", b)
    i, j = saga_cuts(a, b, rng, token_bits=token_bits)
    return np.concatenate([a[:i], b[j:]]), np.concatenate([b[:j], a[i:]])


def one_point_crossover(
    a: np.ndarray, b: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """One-point crossover of two bit strings of equal, fixed length (the eye chromosome).

    The cut is uniform over the L + 1 bit boundaries, both ends included, as in
    ``saga_crossover``; a cut at an end hands back copies of the parents, swapped or not.

    Args:
      a: (L,) parent A, 0/1 values.
      b: (L,) parent B, 0/1 values.
      rng: the only source of randomness.

    Returns:
      Two new (L,) uint8 arrays, A[:c] + B[c:] and B[:c] + A[c:].
    """
    a = _check_bits("a", a)
    b = _check_bits("b", b)
    if len(a) != len(b):
        raise ValueError(f"parents must have equal lengths, got {len(a)} and {len(b)}")
    cut = int(rng.integers(len(a) + 1))
    return np.concatenate([a[:cut], b[cut:]]), np.concatenate([b[:cut], a[cut:]])
