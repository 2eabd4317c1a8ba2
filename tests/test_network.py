"""The controller networks: oscillation, veto, noise, delays, outputs, batching."""

import numpy as np
import pytest

from sagabot.evolution.controller.network import (
    EXCITATORY,
    FIRST_HIDDEN,
    FIRST_OUTPUT,
    INHIBITORY,
    Network,
    NetworkBatch,
    NetworkParams,
)

QUIET = NetworkParams(noise=0.0, excitatory_weight=1.0)
PHOTO_LEFT = 6
HIDDEN = FIRST_HIDDEN


def drive(value, n=1):
    """(n, 8) input drives: ``value`` into the left photoreceptor unit, 0 elsewhere."""
    inputs = np.zeros((n, 8))
    inputs[:, PHOTO_LEFT] = value
    return inputs


def run(network, inputs, slices, params=QUIET, keys=None):
    batch = NetworkBatch([network], np.zeros(1, np.uint64) if keys is None else keys, params)
    return np.array([batch.tick(inputs)[0].copy() for _ in range(slices)])


def test_two_units_wired_as_a_sawtooth_oscillate():
    # A excites itself and B; B inhibits A. A ramps up until B's step output vetoes it.
    a, b = PHOTO_LEFT, HIDDEN
    net = Network(1, [(a, a, EXCITATORY), (a, b, EXCITATORY), (b, a, INHIBITORY)])
    trace = run(net, drive(0.2), 60)[:, a]
    drops = np.flatnonzero((trace[:-1] > 0) & (trace[1:] == 0)) + 1
    periods = np.diff(drops)
    assert len(drops) >= 5 and (periods == periods[0]).all(), "periodic"
    first = trace[drops[1] : drops[2]]
    ramp = first[1:]  # after the reset to 0 it climbs each slice
    assert first[0] == 0 and (np.diff(ramp[: np.argmax(ramp) + 1]) > 0).all()
    assert ramp.max() > QUIET.inhibit_threshold


def test_any_inhibitory_input_vetoes_the_excitatory_output():
    a = PHOTO_LEFT
    inputs = drive(2.0)
    inputs[:, 0] = 1.0  # the front bumper unit, strongly on, inhibits A
    alone = run(Network(1, []), inputs, 5)[:, a]
    vetoed = run(Network(1, [(0, a, INHIBITORY)]), inputs, 5)[:, a]
    assert (alone > 0.9).all()
    assert vetoed[0] > 0.9 and (vetoed[QUIET.delay :] == 0).all()


def test_inhibitory_output_ignores_inhibition():
    # B is vetoed by the bumper unit but still inhibits C through its step output.
    b, c = HIDDEN, HIDDEN + 1
    inputs = drive(2.0)
    inputs[:, 0] = 1.0
    net = Network(
        2,
        [
            (PHOTO_LEFT, b, EXCITATORY),
            (0, b, INHIBITORY),
            (b, c, INHIBITORY),
            (PHOTO_LEFT, c, EXCITATORY),
        ],
    )
    trace = run(net, inputs, 6)
    assert (trace[2:, b] == 0).all() and (trace[3:, c] == 0).all()


def test_noise_is_zero_mean_and_bounded():
    params = NetworkParams(noise=0.1)
    n = 2000
    batch = NetworkBatch([Network(0, [])] * n, np.arange(n, dtype=np.uint64), params)
    values = np.concatenate([batch.tick(drive(0.5, n))[:, PHOTO_LEFT] for _ in range(5)])
    deviation = values - np.tanh(0.5)
    assert np.abs(deviation).max() <= 0.1
    assert abs(deviation.mean()) < 0.003
    assert deviation.std() == pytest.approx(0.1 / np.sqrt(3), rel=0.05)


@pytest.mark.parametrize("delay", [1, 2, 5])
def test_delays_delay_by_exactly_their_value(delay):
    params = NetworkParams(noise=0.0, delay=delay, excitatory_weight=1.0)
    net = Network(1, [(PHOTO_LEFT, HIDDEN, EXCITATORY)])
    trace = run(net, drive(1.0), 12, params)[:, HIDDEN]
    assert (trace[:delay] == 0).all()
    assert trace[delay] == pytest.approx(np.tanh(np.tanh(1.0)))


def test_a_network_without_links_drives_neither_wheel():
    batch = NetworkBatch([Network(2, [])], np.zeros(1, np.uint64), QUIET)
    motors = batch.step(np.ones((1, 6)), np.ones((1, 2)))
    assert motors.tolist() == [[0.0, 0.0]]
    noisy = NetworkBatch([Network(2, [])] * 500, np.arange(500, dtype=np.uint64))
    mean = np.mean([noisy.step(np.zeros((500, 6)), np.zeros((500, 2))) for _ in range(4)])
    assert abs(mean) < 0.005


def test_outputs_are_differenced_into_the_two_motors():
    # Photoreceptor -> left-forward output unit only: the left wheel turns forward.
    net = Network(0, [(PHOTO_LEFT, FIRST_OUTPUT, EXCITATORY)])
    batch = NetworkBatch([net], np.zeros(1, np.uint64), QUIET)
    motors = batch.step(np.zeros((1, 6)), np.array([[1.0, 0.0]]))
    assert motors[0, 0] == pytest.approx(np.tanh(np.tanh(1.0))) and motors[0, 1] == 0


def test_a_network_behaves_the_same_in_any_batch():
    rng = np.random.default_rng(0)
    nets = []
    for hidden in (0, 1, 3, 6):
        units = FIRST_HIDDEN + hidden
        links = np.column_stack(
            [rng.integers(0, units, 20), rng.integers(0, units, 20), rng.integers(0, 2, 20)]
        )
        nets.append(Network(hidden, links))
    keys = np.arange(4, dtype=np.uint64) + 10
    inputs = rng.uniform(0, 1, (30, 4, 8))
    together = NetworkBatch(nets, keys)
    joint = np.array([together.step(x[:, :6], x[:, 6:]) for x in inputs])
    for k in range(4):
        alone = NetworkBatch([nets[k]], keys[k : k + 1])
        own = np.array([alone.step(x[k : k + 1, :6], x[k : k + 1, 6:]) for x in inputs])
        np.testing.assert_array_equal(joint[:, k : k + 1], own)


def test_a_part_of_a_batch_steps_as_it_does_in_the_batch():
    rng = np.random.default_rng(3)
    nets = []
    for hidden in (2, 0, 5, 1, 3, 0, 4):
        units = FIRST_HIDDEN + hidden
        count = int(rng.integers(5, 30))
        links = np.column_stack(
            [
                rng.integers(0, units, count),
                rng.integers(0, units, count),
                rng.integers(0, 2, count),
            ]
        )
        nets.append(Network(hidden, links))
    whole = NetworkBatch(nets, np.arange(7, dtype=np.uint64) + 40)
    parts = [whole.part(0, 2), whole.part(2, 3), whole.part(3, 7)]
    for x in rng.uniform(0, 1, (25, 7, 8)):
        joint = whole.step(x[:, :6], x[:, 6:])
        own = [
            part.step(x[a:b, :6], x[a:b, 6:])
            for part, (a, b) in zip(parts, [(0, 2), (2, 3), (3, 7)], strict=True)
        ]
        np.testing.assert_array_equal(np.concatenate(own), joint)
        np.testing.assert_array_equal(np.concatenate([p.activity for p in parts]), whole.activity)


def test_network_json_round_trips():
    net = Network(2, [(0, 13, EXCITATORY), (12, 8, INHIBITORY)])
    assert Network.from_dict(net.to_dict()) == net


@pytest.mark.parametrize(
    "bad",
    [
        {"n_hidden": -1, "links": []},
        {"n_hidden": 0, "links": [(0, 12, 0)]},
        {"n_hidden": 1, "links": [(0, 12, 2)]},
    ],
)
def test_malformed_networks_are_refused(bad):
    with pytest.raises(ValueError):
        Network(**bad)
