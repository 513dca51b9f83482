"""State estimates and links (swarmlift.links): measured against what was configured."""

import math

import numpy as np
import pytest
from helpers.stats import assert_white_noise, binomial_bounds

from conftest import ROOT
from swarmlift import inprocess
from swarmlift.links import EstimateParams, Estimator, LinkParams, Links
from swarmlift.physics_params import PhysicsError
from swarmlift.scenario import ScenarioError, read_raw, with_changes
from swarmlift.world import World

NOMINAL = read_raw(ROOT / 'swarmlift' / 'scenarios' / 'nominal.yaml')


def test_without_estimates_or_links_the_agents_get_the_truth_at_once():
    w = World(with_changes(NOMINAL, {}))
    out, got = w.outgoing()
    assert got is None and w.links is None and w.estimator is None
    assert out.tick == w.tick and np.shares_memory(out.r, w.x)   # the state itself, no copy


def test_white_noise_has_the_configured_mean_and_deviation():
    est = Estimator(EstimateParams(position_noise=0.3, velocity_noise=0.05, seed=4), 500, 0.01)
    r, v = np.zeros((500, 3)), np.ones((500, 3))
    draws = [est.estimate(r, v) for _ in range(40)]
    er = np.array([d[0] for d in draws])
    ev = np.array([d[1] for d in draws]) - 1.0
    for e, sigma in ((er, 0.3), (ev, 0.05)):   # 60000 samples each
        assert_white_noise(e, sigma)


def test_the_bias_walks_at_the_configured_rate():
    walk, period, ticks = 0.02, 0.01, 400
    est = Estimator(EstimateParams(position_bias_walk=walk, seed=5), 2000, period)
    r = np.zeros((2000, 3))
    for _ in range(ticks):
        er, _ = est.estimate(r, r)
    # a random walk: after 4 s its spread is walk * sqrt(4 s), the same for every agent
    assert_white_noise(er, walk * math.sqrt(ticks * period))
    assert np.array_equal(er, est.bias_r)   # no white noise configured: the bias alone


def test_states_arrive_the_configured_ticks_late_and_drop_at_the_configured_rate():
    sc = with_changes(NOMINAL, {'links.state_latency': 0.03, 'links.state_loss': 0.05,
                                'links.seed': 9})
    w = World(sc)
    u = w.engine.hover_input()
    ticks, dropped = 600, 0
    for _ in range(ticks):
        out, got = w.outgoing()
        assert out.tick == max(0, w.tick - 3)   # composed 3 ticks (30 ms) ago
        dropped += int((~got).sum())
        w.step(u, got)
    lo, hi = binomial_bounds(0.05, ticks * w.n)
    assert lo < dropped < hi, (dropped, lo, hi)


def test_commands_arrive_late_and_a_vehicle_holds_the_last_it_got():
    n = 3
    hover = np.tile([0.0, 0.0, 40.0], (n, 1))
    links = Links(LinkParams(command_latency=0.02), n, 0.01, hover)
    applied = []
    for tick in range(6):
        u = np.full((n, 3), float(tick))
        sent = np.array([True, tick % 2 == 0, False])   # agent 3 never gets a state
        applied.append(links.commands(tick, u, sent).copy())
    applied = np.array(applied)
    # agent 1: the command of two ticks before; hover until the first arrives
    np.testing.assert_array_equal(applied[:2, 0], hover[:2])
    np.testing.assert_array_equal(applied[2:, 0, 0], [0, 1, 2, 3])
    # agent 2 sends every other tick: its vehicle holds the last one that came
    np.testing.assert_array_equal(applied[2:, 1, 0], [0, 0, 2, 2])
    # agent 3 sends nothing: its vehicle holds the hover command
    np.testing.assert_array_equal(applied[:, 2], np.tile(hover[2], (6, 1)))


def test_command_loss_drops_at_the_configured_rate():
    n, ticks, p = 50, 400, 0.1
    links = Links(LinkParams(command_loss=p, seed=3), n, 0.01, np.zeros((n, 3)))
    arrived = 0
    for tick in range(1, ticks + 1):
        held = links.commands(tick, np.full((n, 3), float(tick)), np.ones(n, bool))
        arrived += int((held[:, 0] == tick).sum())
    lo, hi = binomial_bounds(1 - p, ticks * n)
    assert lo < arrived < hi, (arrived, lo, hi)


def test_the_same_seed_draws_the_same_and_another_seed_does_not():
    changes = {'estimate.position_noise': 0.2, 'links.state_loss': 0.1,
               'links.command_latency': 0.01, 'links.command_loss': 0.1}
    runs = [inprocess.run(with_changes(NOMINAL, {**changes, 'links.seed': s,
                                                 'estimate.seed': s}), duration=2.0).traj
            for s in (1, 1, 2)]
    assert np.array_equal(runs[0]['r_a'], runs[1]['r_a'])
    assert not np.array_equal(runs[0]['r_a'], runs[2]['r_a'])
    # and the noise reached the law: not the run without it
    clean = inprocess.run(with_changes(NOMINAL, {}), duration=2.0).traj
    assert np.abs(runs[0]['r_a'] - clean['r_a']).max() > 1e-4


def test_bad_estimate_and_link_settings_name_the_field():
    with pytest.raises(ScenarioError) as err:
        with_changes(NOMINAL, {'links.state_loss': 1.0, 'estimate.position_noise': -1,
                               'links.jitter': 1})
    text = '\n'.join(err.value.errors)
    assert 'links.state_loss' in text and 'estimate.position_noise' in text and \
        'links.jitter: unknown key' in text
    with pytest.raises(ScenarioError, match='multiple of the control period'):
        with_changes(NOMINAL, {'links.state_latency': 0.015})
    with pytest.raises(PhysicsError, match='command_latency'):
        LinkParams(command_latency=0.004).delays(0.01)


def test_measured_neighbours_are_where_the_agent_sees_them_free_of_their_biases():
    """With estimate.neighbours: measured, agent k has agent j at its own estimate plus the
    true offset, with white noise of relative_noise; the estimates' own draws are unchanged."""
    n = 40
    rng = np.random.default_rng(1)
    r = rng.normal(size=(n, 3))
    plain = Estimator(EstimateParams(position_bias_walk=0.5, seed=6), n, 0.01)
    est = Estimator(EstimateParams(position_bias_walk=0.5, neighbours='measured',
                                   relative_noise=0.2, seed=6), n, 0.01)
    draws = []
    for _ in range(30):
        r_hat, _ = est.estimate(r, r)
        assert np.array_equal(r_hat, plain.estimate(r, r)[0])
        seen = est.measure(r, r_hat)
        draws.append(seen - (r_hat[:, None, :] + r[None, :, :] - r[:, None, :]))
    assert_white_noise(np.array(draws), 0.2)   # 144000 samples
    exact = Estimator(EstimateParams(position_bias_walk=0.5, neighbours='measured', seed=6), n,
                      0.01)
    r_hat, _ = exact.estimate(r, r)
    seen = exact.measure(r, r_hat)
    # the offset an agent measures to a neighbour is the true one, whatever either's bias
    np.testing.assert_allclose(seen[3, 7] - seen[3, 3], r[7] - r[3], atol=1e-12)
    world = World(with_changes(NOMINAL, {'estimate.neighbours': 'measured'}))
    out, _ = world.outgoing()
    obs = inprocess.observations(out, world.sc, 0.0, 0.0)
    assert [p for _, p, _ in obs(0).neighbours] == \
        [tuple(out.measured[0, j]) for j in out.seen.neighbours[0]]
    with pytest.raises(ScenarioError, match='estimate.neighbours'):
        with_changes(NOMINAL, {'estimate.neighbours': 'guessed'})
