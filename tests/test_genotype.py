"""The genotype: every bit string decodes, JSON round-trips, generation 0 is as the paper's."""

import json
import math

import numpy as np
import pytest

from sagabot.evolution.controller.genotype import (
    EYE_BITS,
    Genotype,
    codons,
    decode,
    decode_eyes,
    decode_network,
    random_genotype,
)
from sagabot.evolution.controller.network import FIRST_HIDDEN, Network
from sagabot.hal.api import ACCEPT_RANGE, MOUNT_RANGE


def assert_well_formed(network: Network):
    assert network.n_units >= FIRST_HIDDEN
    links = network.links
    assert links.shape[1:] == (3,)
    if links.size:
        assert links[:, :2].min() >= 0 and links[:, :2].max() < network.n_units
        assert set(np.unique(links[:, 2])) <= {0, 1}


def test_every_bit_string_decodes_to_a_well_formed_network():
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(6000):  # random strings of any length, including empty and partial codons
        assert_well_formed(decode_network(rng.integers(0, 2, int(rng.integers(0, 3000)))))
        checked += 1
    for _ in range(200):  # and mutated and cut-and-spliced generation-0 genotypes
        bits = random_genotype(rng).network
        for _ in range(20):
            flips = rng.random(bits.size) < 0.01
            bits = np.where(flips, 1 - bits, bits)
            cut = int(rng.integers(0, bits.size + 1))
            bits = np.concatenate(
                [bits[:cut], rng.integers(0, 2, int(rng.integers(0, 40))), bits[cut:]]
            ).astype(np.uint8)
            assert_well_formed(decode_network(bits))
            checked += 1
    assert checked >= 10_000


def test_generation_zero_has_about_1000_bits_and_one_or_two_hidden_units():
    rng = np.random.default_rng(1)
    genotypes = [random_genotype(rng) for _ in range(300)]
    hidden = {decode_network(g.network).n_hidden for g in genotypes}
    assert hidden == {1, 2}
    assert {len(g) for g in genotypes} == {1000}
    links = [len(decode_network(g.network).links) for g in genotypes]
    assert 8 < np.mean(links) < 40


@pytest.mark.parametrize(("junk", "links"), [(0.85, 16.7), (0.55, 50.2), (0.0, 111.5)])
def test_the_junk_share_sets_how_many_links_generation_zero_has(junk, links):
    """Of about 111.5 codons that are not unit markers (125 less 13 or 14), 1 - junk are links."""
    rng = np.random.default_rng(2)
    genotypes = [random_genotype(rng, junk=junk) for _ in range(400)]
    counts = [len(decode_network(g.network).links) for g in genotypes]
    assert abs(np.mean(counts) - links) < 0.05 * links + 1
    assert {decode_network(g.network).n_hidden for g in genotypes} == {1, 2}


@pytest.mark.parametrize("junk", [-0.1, 1.0, 1.5])
def test_a_junk_share_outside_zero_to_one_is_refused(junk):
    with pytest.raises(ValueError, match=rf"junk must be a share in \[0, 1\), got {junk}"):
        random_genotype(np.random.default_rng(0), junk=junk)


def test_junk_before_the_first_marker_is_neutral():
    rng = np.random.default_rng(2)
    genotype = random_genotype(rng)
    junk = np.unpackbits(np.array([200, 5, 17], dtype=np.uint8))  # junk, then two link codons
    assert decode_network(np.concatenate([junk, genotype.network])) == decode_network(
        genotype.network
    )


def test_link_targets_are_relative_so_moved_unit_genes_keep_their_wiring():
    # Unit genes: marker then links. Swapping two genes keeps each gene's link offsets.
    def gene(*link_codons):
        return [240, *link_codons]

    def link(offset, inhibitory=False):
        return (offset + 8) << 2 | (3 if inhibitory else 0)

    genes = [gene() for _ in range(12)] + [gene(link(-5), link(4, True)), gene(link(1))]
    swapped = genes[:12] + [genes[13], genes[12]]

    def offsets(gene_list):
        """Each unit's (offset, kind) link list."""
        codes = np.array([codon for g in gene_list for codon in g], dtype=np.uint8)
        net = decode_network(np.unpackbits(codes))
        out = {}
        for source, target, kind in net.links.tolist():
            out.setdefault(source, []).append(((target - source) % net.n_units, kind))
        return out

    before, after = offsets(genes), offsets(swapped)
    assert before[12] == after[13] and before[13] == after[12]


def test_eye_chromosome_spans_both_ranges():
    low = decode_eyes(np.zeros(EYE_BITS, np.uint8))
    assert (low.mount, low.accept) == (MOUNT_RANGE[0], ACCEPT_RANGE[0])
    # Gray code: 10000000 is the top value of a field.
    top = np.array([1, 0, 0, 0, 0, 0, 0, 0] * 2, np.uint8)
    high = decode_eyes(top)
    assert high.mount == pytest.approx(MOUNT_RANGE[1])
    assert high.accept == pytest.approx(ACCEPT_RANGE[1])


def test_one_eye_bit_flip_is_often_one_step():
    rng = np.random.default_rng(3)
    step = (MOUNT_RANGE[1] - MOUNT_RANGE[0]) / 255
    moves = []
    for _ in range(500):
        bits = rng.integers(0, 2, EYE_BITS).astype(np.uint8)
        flipped = bits.copy()
        flipped[int(rng.integers(0, 8))] ^= 1
        moves.append(round(abs(decode_eyes(bits).mount - decode_eyes(flipped).mount) / step))
    assert min(moves) == 1 and np.mean(np.array(moves) == 1) > 0.1


def test_genotype_network_and_eyes_serialise_to_json_and_load_back_exactly():
    rng = np.random.default_rng(4)
    eyes = rng.integers(0, 2, EYE_BITS)
    for genotype in (
        random_genotype(rng),
        Genotype(eyes=eyes, network=rng.integers(0, 2, 1003)),  # a partial trailing codon
        Genotype(eyes=eyes, network=np.zeros(0, np.uint8)),
    ):
        text = json.dumps(genotype.to_dict())
        loaded = Genotype.from_dict(json.loads(text))
        assert loaded == genotype and len(loaded) == len(genotype)
        eyes_decoded, net = decode(loaded)
        assert Network.from_dict(json.loads(json.dumps(net.to_dict()))) == net
        assert math.isfinite(eyes_decoded.mount) and math.isfinite(eyes_decoded.accept)


def test_codons_ignore_a_trailing_partial_codon():
    bits = np.array([1, 1, 1, 0, 0, 0, 0, 1, 1, 0, 1], np.uint8)
    assert codons(bits).tolist() == [0b11100001]


BAD_JSON = [
    {"eyes": "01" * 8, "network": "012"},
    {"eyes": "0" * 15, "network": ""},
    {"eyes": "0" * 16, "network": 5},
]


@pytest.mark.parametrize("data", BAD_JSON)
def test_bad_genotype_json_is_refused(data):
    with pytest.raises(ValueError):
        Genotype.from_dict(data)
