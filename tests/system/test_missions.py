"""System tests: the launcher's real processes, real topics, real signals.

Each test starts ``scripts/run_mission`` (inside the suite's loopback-only namespace) and reads
what it printed and wrote in its run folder.
"""

import ast
import json
import math
import os
import pathlib
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml
from helpers.runs import TRIO, agent_events, read_pids, wait_for
from helpers.stats import assert_white_noise, binomial_bounds

from conftest import CASE1_BAG_S, finish, launch
from swarmlift import inprocess, scenario
from swarmlift_ros import scenarios as shipped

ROOT = pathlib.Path(__file__).resolve().parents[2]
HELPERS = ROOT / 'tests' / 'helpers'
pytestmark = [pytest.mark.ros, pytest.mark.slow]


def run_summary(run_dir):
    return json.loads((pathlib.Path(run_dir) / 'summary.json').read_text())


def policies(pid: int) -> set[int]:
    """The scheduling policies of every thread of a process (os.SCHED_*)."""
    return {os.sched_getscheduler(int(tid)) for tid in os.listdir(f'/proc/{pid}/task')}


def test_agents_use_only_their_own_topics_and_ctrl_c_cleans_up(procs, ros_context, tmp_path):
    import rclpy
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', ['nominal', '--no-record', '--scheduling', 'batch'],
                   run_dir)
    node = rclpy.create_node('graph_probe', context=ros_context)
    n = 7
    deadline = time.monotonic() + 60
    names = set()
    while time.monotonic() < deadline:
        names = set(node.get_fully_qualified_node_names())
        if all(f'/agent_{k}/agent' in names for k in range(1, n + 1)) and '/sim' in names:
            break
        time.sleep(0.2)
    assert all(f'/agent_{k}/agent' in names for k in range(1, n + 1)), names
    time.sleep(2.0)  # let every endpoint be discovered
    infrastructure = {'/rosout', '/parameter_events'}  # ROS logging; no world data
    for k in range(1, n + 1):
        subs = {t for t, _ in node.get_subscriber_names_and_types_by_node('agent',
                                                                            f'/agent_{k}')}
        pubs = {t for t, _ in node.get_publisher_names_and_types_by_node('agent',
                                                                          f'/agent_{k}')}
        assert subs == {f'/agent_{k}/state', '/mission', '/mission/goals', '/clock'}, (k, subs)
        assert pubs - infrastructure == {f'/agent_{k}/cmd'}, (k, pubs)
    # nobody but observers reads the payload's state; every state topic has one reader
    readers = {i.node_namespace for i in node.get_subscriptions_info_by_topic('/payload/state')}
    assert not any(ns.startswith('/agent_') for ns in readers)
    for k in range(1, n + 1):
        info = node.get_subscriptions_info_by_topic(f'/agent_{k}/state')
        assert [i.node_namespace for i in info] == [f'/agent_{k}']
    node.destroy_node()
    # Ctrl-C of the launcher: every process it started is gone, by PID
    pids = json.loads((run_dir / 'pids.json').read_text())
    assert len(pids) == n + 1
    # nothing scheduled by sim time: the sim did not wait for the launcher to hear the clock
    assert yaml.safe_load((run_dir / 'sim.yaml').read_text())['/sim']['ros__parameters'][
        'wait_for_launcher'] is False
    # --scheduling batch: every thread of the sim and of every agent, the middleware's too, runs
    # under SCHED_BATCH (swarmlift_ros.process.set_scheduling), the launcher itself not
    # each node sets it once its parameters are read, which on a busy machine can come after
    # the node is in the graph and the wait above
    deadline = time.monotonic() + 30
    for name, pid in pids.items():
        while policies(pid) != {os.SCHED_BATCH} and time.monotonic() < deadline:
            time.sleep(0.2)
        assert policies(pid) == {os.SCHED_BATCH}, name
    assert policies(child.pid) == {os.SCHED_OTHER}
    os.kill(child.pid, signal.SIGINT)
    out, _ = child.popen.communicate(timeout=30)
    assert child.popen.returncode != 0
    assert 'interrupted' in out.decode()
    for name, pid in pids.items():
        assert not pathlib.Path(f'/proc/{pid}').exists() or \
            pathlib.Path(f'/proc/{pid}/stat').read_text().split()[2] == 'Z', name


def dropped_by(log: pathlib.Path) -> dict:
    """What an agent's final log line says it dropped, by reason."""
    m = re.findall(r'messages dropped in all: (\{.*\})', log.read_text())
    return ast.literal_eval(m[-1]) if m else {}


def on_a_host_of_its_own(run_dir, child, cmd):
    """``cmd`` run on a computer of its own plugged into the switch of the --hosts mission of
    ``run_dir`` (python -m swarmlift_sandbox.hosts, in the launcher's namespace: 198.18.0.250)."""
    deadline = time.monotonic() + 60
    while not (run_dir / 'env.json').exists():
        assert time.monotonic() < deadline and child.alive()
        time.sleep(0.05)
    env = json.loads((run_dir / 'env.json').read_text())
    pid = env['launcher_pid']
    return ['nsenter', f'--net=/proc/{pid}/ns/net', f'--mount=/proc/{pid}/ns/mnt', '--',
            sys.executable, '-m', 'swarmlift_sandbox.hosts', env['ROS_DOMAIN_ID'], '--', *cmd]


@pytest.mark.alone   # its flood on the swarm's two cores is the load it is sized for
@pytest.mark.parametrize('layout', ['one host', 'hosts'])
def test_lockstep_run_under_attack_equals_inprocess_run(procs, tmp_path, layout, request):
    """An intruder without the run's key forges and replays states to agent 2, forges its
    commands and the mission: all dropped and counted, the run is the in-process one. On the
    hosts layout (the red team) the intruder is a computer of its own plugged into the
    swarm's switch (python -m swarmlift_sandbox.hosts: a host on the bridge, 198.18.0.250), and it
    also replays agent 2's states and commands and the mission of an earlier run's bag (the
    short nominal one) with scripts/replay's program while the mission flies."""
    # a loss timeout of 2 s, not 0.5: the flood (the intruder and the replayed bag) runs on the
    # swarm's own two cores and can starve an agent that is not the target for 0.5 s, a loss,
    # so not the in-process run. A
    # process starved by a flooder on its own CPU is a known limit (docs/known-limits.md), not
    # what the seals are tested for here; the sim still waits for every answer of every tick
    scen = tmp_path / 'nominal_100hz.yaml'
    scen.write_text(f'extends: {TRIO}\nname: trio_100hz\n'
                    'sim: {output_rate: 100.0, loss_timeout: 2.0}\n')
    run_dir = tmp_path / 'run'
    hosts = ['--hosts'] if layout == 'hosts' else []
    # the earlier run's bag, before this mission starts (a session fixture: made once)
    bag = request.getfixturevalue('short_bag') if hosts else None
    # at twice real time at most: the intruder must be up and see /clock past 2 s, and attack,
    # before the end (the same test without the seals missed it uncapped once)
    child = launch(procs, 'launcher', [str(scen), '--duration', '20', '--no-record',
                                       '--max-speed', '2', *hosts], run_dir)
    attack = [sys.executable, str(HELPERS / 'intruder.py'), '2', '20']
    if hosts:
        # at the recorded pace (200 messages/s), looped for as long as the intruder attacks (at
        # ten times that pace, on these two cores, agent 2 was lost: docs/known-limits.md)
        replay = (f'{sys.executable} -m swarmlift_bags.replay {bag} --loop --topics '
                  f'/agent_2/state /agent_2/cmd /mission > {tmp_path}/replay.log 2>&1 & R=$!;')
        attack = on_a_host_of_its_own(run_dir, child, [
            'sh', '-c', f'{replay} {" ".join(attack)}; kill -INT $R; wait'])
    intruder = procs.start('intruder', attack, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    finish(child, 300)
    out = intruder.popen.communicate(timeout=60)[0].decode()
    assert out.strip(), f'the intruder said nothing; its exit {intruder.popen.returncode}'
    lines = [line for line in out.splitlines() if line.startswith('{')]
    assert lines, f'the intruder printed no JSON line (exit {intruder.popen.returncode}):\n{out}'
    sent = json.loads(lines[-1])
    if hosts:   # the earlier run's messages went out while the mission flew
        log = (tmp_path / 'replay.log').read_text()
        m = re.search(r'replay: (?:published|interrupted after) (\d+) messages', log)
        assert m and int(m.group(1)) > 100, log
    early = sent.pop('early_commands')   # before the sim's first tick (timing: 0 or more)
    assert sent == {'forged_states': 20, 'replayed_states': 20, 'garbage_states': 20,
                    'forged_commands': 20, 'forged_missions': 20}, out
    assert (run_dir / 'auth.key').stat().st_mode & 0o777 == 0o600
    # dropped on both sides (a reader keeps the last 10: a burst may lose some before they
    # are taken; most must come through to be dropped)
    reasons = run_summary(run_dir)['rejected_by_reason']
    assert set(reasons) == {'unauthenticated'} and reasons['unauthenticated'] >= 10, reasons
    print(f'the intruder sent {early} commands before tick 0; the sim rejected {reasons}')
    agent_2 = dropped_by(run_dir / 'agent_2.log')
    assert set(agent_2) == {'unauthenticated', 'replayed'}, agent_2
    # on hosts the earlier run's bag floods agent 2's reader (it keeps the last 10) while the
    # intruder's own replays come: some of those are pushed out before they are taken; every
    # one taken is dropped
    assert agent_2['replayed'] >= (1 if hosts else 10), agent_2
    assert agent_2['unauthenticated'] >= 30, agent_2
    for k in (1, 3):  # the forged missions, dropped by every agent (the mission's reader
        # keeps the last one only, polled between ticks)
        dropped = dropped_by(run_dir / f'agent_{k}.log')
        assert set(dropped) == {'unauthenticated'} and dropped['unauthenticated'] >= 1, k
    dist = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(scenario.load(scen), duration=20.0).traj
    assert dist['t'].shape == (2001,)  # every control tick of 20 s
    diffs = {key: float(np.abs(dist[key] - ref[key]).max())
             for key in ('r_P', 'R', 'w', 'r_a', 'nodes', 'tensions', 'p')}
    print(f'distributed - in-process, max over 2001 ticks: {diffs}')
    assert max(diffs.values()) <= 1e-9, diffs


@pytest.mark.alone   # it times the capped pace
def test_the_typed_tick_path_flies_the_same_run_capped_and_each_stage_is_profiled(
        procs, tmp_path, monkeypatch):
    """The fallback tick path (rclpy's executor and serialization) flies the in-process run bit
    for bit, as the default does, and a lock-step run capped at half real time keeps the cap
    (the pace is the tick loop's, whichever path); SWARMLIFT_TICK_PROFILE=1 makes the sim and
    every agent log the CPU of each stage of their tick (what scripts/bench_lockstep --stages
    reads)."""
    from swarmlift_ros import tickprofile
    monkeypatch.setenv(tickprofile.ENV, '1')
    run_dir = tmp_path / 'run'
    # a cap below what any machine of ours reaches uncapped on this path, profiled: a slow
    # hour's typed path reached 0.41x under a cap of 0.5x, so the test measured the machine
    finish(launch(procs, 'launcher', ['nominal', '--duration', '2', '--no-record',
                                      '--tick-path', 'typed', '--max-speed', '0.25'],
                  run_dir), 300)
    s = run_summary(run_dir)['summary']
    assert s['real_time_factor'] == pytest.approx(0.25, abs=0.015)
    assert s['agents_lost'] == 0 and s['commands_rejected'] == 0
    dist = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(shipped.load_scenario('nominal'), duration=2.0).traj
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
        assert np.array_equal(dist[key], ref[key]), key   # neither path nor pace changes it
    # every reader acknowledged at once at the end (Fast DDS's 3 s heartbeat made the sim wait
    # its whole ACK_WAIT, every mission: isolation.HEARTBEAT)
    assert 'not every reader acknowledged' not in (run_dir / 'sim.log').read_text()
    sim = tickprofile.parse((run_dir / 'sim.log').read_text())
    assert sim['ticks'] == 200 and {'wait', 'check', 'physics', 'sense', 'encode', 'seal',
                                     'publish', 'observers'} <= set(sim['us_per_tick']), sim
    for k in range(1, 8):
        agent = tickprofile.parse((run_dir / f'agent_{k}.log').read_text())
        assert agent['ticks'] == 201, (k, agent)   # ticks 0..200 answered
        assert {'check', 'law', 'encode+seal', 'publish'} <= set(agent['us_per_tick'])
        assert all(v >= 0 for v in agent['us_per_tick'].values())
        # each thread's context switches per tick: an agent that waits for every state
        switches = agent['switches_per_tick']
        assert set(switches) == {'voluntary', 'involuntary'} and switches['voluntary'] > 0


def test_a_mission_of_more_than_32_agents_flies(procs, tmp_path):
    """Every agent of a 33-agent swarm is found and answers (without the isolation's Fast DDS
    profile, agents 33 on were never discovered: isolation.MAX_PARTICIPANTS)."""
    scen = tmp_path / 'nominal_33.yaml'
    scen.write_text(f'extends: {ROOT / "swarmlift/scenarios/nominal.yaml"}\nname: nominal_33\n'
                    'physics: {n: 33}\n')
    run_dir = tmp_path / 'run'
    finish(launch(procs, 'launcher', [str(scen), '--duration', '0.5', '--no-record'],
                  run_dir), 600)
    assert 'all 33 agents are in' in (run_dir / 'sim.log').read_text()
    assert run_summary(run_dir)['events'][-1]['kind'] == 4   # complete, nobody lost
    assert not [e for e in run_summary(run_dir)['events'] if e['kind'] == 1]


@pytest.mark.parametrize('layout', ['one host', 'hosts'])
def test_the_same_attack_without_the_seals_steers_the_swarm(procs, tmp_path, layout):
    """What the seals buy: with --no-auth the same intruder's states reach agent 2 and its
    answers (or the intruder's commands) reach the sim, and the run leaves the in-process
    one; on the hosts layout from the intruder's own computer on the switch."""
    run_dir = tmp_path / 'run'
    hosts = ['--hosts'] if layout == 'hosts' else []
    # at real time: the intruder must be up and see /clock past 2 s before the 8 s end
    # (uncapped, a mission on hosts can fly them before the intruder's host, imports and
    # discovery are done: it would never see the sim fly)
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '8', '--no-record',
                                       '--no-auth', '--max-speed', '1', *hosts], run_dir)
    # no early commands: unsealed they would take agent 2's lock, and the sim would wait its
    # startup timeout (60 s) for agent 2's first answer; the forged states are enough
    attack = [sys.executable, str(HELPERS / 'intruder.py'), '2', '20', '--no-early']
    if hosts:
        attack = on_a_host_of_its_own(run_dir, child, attack)
    intruder = procs.start('intruder', attack, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    finish(child, 300)
    out = intruder.popen.communicate(timeout=180)[0].decode()
    assert intruder.popen.returncode == 0, out
    assert not (run_dir / 'auth.key').exists()
    dist = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(scenario.load(TRIO), duration=8.0).traj
    assert float(np.abs(dist['r_a'] - ref['r_a']).max()) > 1e-3
    # bytes that are no AgentState are dropped as such (sealed, they fail the seal first)
    assert dropped_by(run_dir / 'agent_2.log').get('malformed', 0) >= 10


@pytest.mark.long
def test_case3_kill_is_detected_and_the_swarm_copes(procs, tmp_path):
    """Case 3's agent 1, SIGKILLed by the launcher, is declared lost within the loss timeout;
    the six fly on as the in-process run of the same failure does (50 of the scenario's 150 s:
    the six carry the payload on toward the goal, level, agent 1 hanging below its anchor)."""
    run_dir = tmp_path / 'run'
    seconds = 50.0
    out = finish(launch(procs, 'launcher', ['case3_failure', '--no-record', '--duration',
                                            str(seconds)], run_dir), 900)
    m = re.search(r'killed agent 1 \(SIGKILL, pid \d+\) at t = ([\d.]+) s', out)
    assert m, out
    t_kill = float(m.group(1))
    data = run_summary(run_dir)
    lost = [e for e in data['events'] if e['kind'] == 1]
    assert [e['agent'] for e in lost] == [1]
    assert 0.0 <= lost[0]['t'] - t_kill <= 0.5, (t_kill, lost)
    s = data['summary']
    assert s['duration'] == pytest.approx(seconds)
    assert s['agents_lost'] == 1
    traj = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(shipped.load_scenario('case3_failure'), duration=seconds).traj
    assert np.linalg.norm(traj['r_P'][-1] - ref['r_P'][-1]) <= 0.3, (traj['r_P'][-1],
                                                                       ref['r_P'][-1])
    assert traj['R'][:, 2, 2].min() > 0.0
    after = traj['t'] >= 20.0
    assert np.all(traj['nodes'][after, 0, -1, 2] < traj['nodes'][after, 0, 0, 2] - 4.0)


@pytest.mark.long
def test_killed_agent_restarts_and_rejoins(procs, tmp_path):
    """Agent 3's process SIGKILLed at 10 s and started again at 20 s (restart_short.yaml): it
    is declared lost and back, and the mission ends where the in-process run of the same
    failure ends (the process answers again some ticks after 20 s), with agent 3 carrying its
    share again."""
    scen = HELPERS / 'restart_short.yaml'
    run_dir = tmp_path / 'run'
    out = finish(launch(procs, 'launcher', [str(scen), '--no-record'], run_dir), 900)
    assert 'restarting agent 3' in out
    data = run_summary(run_dir)
    kinds = [(e['kind'], e['agent']) for e in data['events'] if e['kind'] in (1, 2)]
    assert kinds == [(1, 3), (2, 3)], data['events']
    lost_t = data['events'][0]['t']
    back_t = [e['t'] for e in data['events'] if e['kind'] == 2][0]
    assert 10.0 <= lost_t <= 11.0 and back_t >= 20.0
    s = data['summary']
    ref = inprocess.run(scenario.load(scen)).summary
    assert abs(s['final_position_error'] - ref.final_position_error) <= 0.1, \
        (s['final_position_error'], ref.final_position_error)
    assert abs(s['final_azimuth_deg'] - ref.final_azimuth_deg) <= 1.0
    assert abs(s['final_elevation_deg'] - ref.final_elevation_deg) <= 1.0
    traj = np.load(run_dir / 'trajectory.npz')
    assert not traj['lost'][-1].any()  # agent 3 flies with the swarm again at the end
    # and carries more than half of its 28 N share: still taking it up at 60 s (the in-process
    # run 21.7 N), later by the ticks its new process took to answer (17.8 N once, on CI)
    assert traj['tensions'][-1][2] > 14.0
    # with no intruder nothing is rejected: the restarted agent's answers to ticks already
    # past are its own (sealed, locked writer), counted apart as late answers
    assert s['commands_rejected'] == 0 and data['rejected_by_reason'] == {}, data
    assert data['late_answers'] >= 0


def test_bad_commands_are_rejected_and_counted(case1_bag):
    run_dir, out = case1_bag
    data = run_summary(run_dir)
    reasons = data['rejected_by_reason']
    # 5 rounds of NaN, wrong id and a sane command, all from a second publisher
    assert reasons == {'unauthenticated': 15}, reasons  # it has not the run's key
    s = data['summary']
    assert s['commands_rejected'] == sum(reasons.values())
    # past the obstacle by 45 s (the payload's and the cables' closest approach are the 150 s
    # run's by 40 s, in-process)
    assert s['min_obstacle_to_payload'] > 0.0 and s['min_obstacle_to_agents'] > 1.0
    assert s['agents_lost'] == 0


def test_launcher_summary_matches_in_process_summary(case1_bag):
    run_dir, _ = case1_bag
    dist = run_summary(run_dir)['summary']
    ref = inprocess.run(shipped.load_scenario('case1_obstacle'),
                        duration=CASE1_BAG_S).summary.as_dict()
    for key in ('final_position_error', 'final_azimuth_deg', 'final_elevation_deg',
                'min_obstacle_to_payload', 'min_agent_separation'):
        assert dist[key] == pytest.approx(ref[key], rel=1e-9, abs=1e-12), key
    assert not math.isnan(dist['real_time_factor'])


def _real_vehicles_and_links(tmp_path, base, name: str, estimate: str = '') -> pathlib.Path:
    """Write ``base`` on multirotors with noisy estimates and late, lossy links, at 100 Hz."""
    scen = tmp_path / f'{name}.yaml'
    scen.write_text(
        f'extends: {base}\nname: {name}\n'
        'vehicle: {model: multirotor}\n'
        f'estimate: {{position_noise: 0.05, velocity_noise: 0.02, seed: 3{estimate}}}\n'
        'links: {state_latency: 0.02, command_latency: 0.01, state_loss: 0.05, '
        'command_loss: 0.05, seed: 4}\n'
        'sim: {output_rate: 100.0}\n')
    return scen


def test_a_multirotor_run_with_noise_latency_and_loss_is_the_in_process_run(procs, tmp_path):
    """With the multirotor vehicles, noisy estimates, late and lossy links all on, the
    distributed lock-step run is the in-process run bit for bit (the sim draws what each agent
    gets as the in-process runner does, and waits only for the agents whose state went out);
    what the agents got, read from the bag, is what was configured; the bag carries each
    vehicle's attitude and thrust on /payload/state and in the scene."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    scen = _real_vehicles_and_links(tmp_path, ROOT / 'swarmlift/scenarios/nominal.yaml',
                                    'nominal_real')
    run_dir = tmp_path / 'run'
    seconds = 6.0
    finish(launch(procs, 'launcher', [str(scen), '--duration', str(seconds)], run_dir), 300)
    got = np.load(run_dir / 'trajectory.npz')
    sc = scenario.load(scen)
    ref = inprocess.run(sc, duration=seconds).traj
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
        assert np.array_equal(got[key], ref[key]), key
    states = {k: {} for k in range(1, 8)}
    thrusts, arrows = [], 0
    topics = ['/payload/state', '/swarm/markers', *(f'/agent_{k}/state' for k in range(1, 8))]
    with open(run_dir / 'run.mcap', 'rb') as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(topics=topics):
            if ch.topic == '/payload/state':
                assert len(m.vehicle_attitudes) == 7
                thrusts.append(list(m.vehicle_thrusts))
            elif ch.topic == '/swarm/markers':
                arrows += sum(mk.ns == 'thrust' for mk in m.markers)
            else:
                states[m.agent_id][m.tick] = m
    thrusts = np.array(thrusts)
    assert thrusts.shape[0] > 300 and thrusts.shape[1] == 7 and arrows >= 7 * 100
    # the vehicles lift the payload's share and their own: about u_hover each, on average (the
    # noise reaches the thrust through the law's derivative term)
    lift = thrusts[-100:].mean(axis=0) / sc.physics.u_hover
    assert np.abs(lift - 1).max() < 0.2, lift
    # what the agents got: 2 ticks late, 5 % lost, noise of the configured deviation
    ticks = sc.ticks_in(seconds) + 1
    slots = 7 * ticks
    received = sum(len(s) for s in states.values())
    lo, hi = binomial_bounds(0.05, slots)
    assert lo < slots - received < hi, (slots - received, lo, hi)
    errors = []
    for k, by_tick in states.items():
        for tick, m in by_tick.items():
            stamp = round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / 0.01)
            assert stamp == max(0, tick - 2), (k, tick, stamp)
            truth = got['r_a'][stamp, k - 1]
            errors.append([m.position.x - truth[0], m.position.y - truth[1],
                           m.position.z - truth[2]])
    assert_white_noise(np.array(errors), 0.05)


@pytest.mark.alone   # the delays and the pace it measures are wall time
@pytest.mark.parametrize('mode', [['--realtime'], ['--hosts', '--max-speed', '1']],
                         ids=['realtime', 'hosts'])
def test_the_links_deliver_what_was_configured_in_real_time_and_on_hosts(procs, tmp_path, mode):
    """Paced by the wall clock, and over the emulated hosts' UDP, the states that go out to the
    agents are the configured 3 ticks late and 10 % of them lost (the sim's own emulation),
    read from the bag as they were sent; and the agents took them so, by their own tally: none
    lost on the way beyond the configured 10 %, none older. The real-time run keeps pace with
    the wall clock, its processes on the default scheduling policy; the hosts run, lock-step,
    is the in-process run bit for bit."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    scen = tmp_path / 'nominal_links.yaml'
    scen.write_text(
        f'extends: {ROOT / "swarmlift/scenarios/nominal.yaml"}\nname: nominal_links\n'
        'links: {state_latency: 0.03, state_loss: 0.1, seed: 5}\n')
    run_dir = tmp_path / 'run'
    child = launch(procs, 'launcher', [str(scen), '--duration', '5', *mode], run_dir)
    wait_for(lambda: len(read_pids(run_dir)) >= 9 or not child.alive(), 60,
             "the mission's nine processes")
    assert child.alive(), 'the mission did not start'
    if mode == ['--realtime']:
        # the default policy: a woken agent runs at once (SCHED_OTHER, not SCHED_BATCH)
        for name, pid in read_pids(run_dir).items():
            assert policies(pid) == {os.SCHED_OTHER}, name
    finish(child, 300)
    s = run_summary(run_dir)['summary']
    assert s['agents_lost'] == 0 and s['commands_rejected'] == 0
    if mode == ['--realtime']:
        assert s['real_time_factor'] == pytest.approx(1.0, abs=0.05)
    else:
        got = np.load(run_dir / 'trajectory.npz')
        ref = inprocess.run(scenario.load(scen), duration=5.0).traj
        for key in ('r_P', 'R', 'r_a', 'tensions', 'p'):
            assert np.array_equal(got[key], ref[key]), key
    sent: dict[int, set[int]] = {}   # tick -> the agents its state went out to
    with open(run_dir / 'run.mcap', 'rb') as f:
        for _, ch, _, m in make_reader(f, decoder_factories=[DecoderFactory()]) \
                .iter_decoded_messages(topics=[f'/agent_{k}/state' for k in range(1, 8)]):
            stamp = round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) / 0.01)
            assert stamp == max(0, m.tick - 3), (ch.topic, m.tick, stamp)
            sent.setdefault(m.tick, set()).add(m.agent_id)
    # a tick that went out to nobody is one the sim did not send (the odds that the link lost
    # all seven states are 1e-7): the drops are counted over the ticks it sent
    slots = 7 * len(sent)
    assert slots > 7 * 300, slots
    lo, hi = binomial_bounds(0.1, slots)
    dropped = slots - sum(len(a) for a in sent.values())
    assert lo < dropped < hi, (dropped, lo, hi)
    # what each agent took (agent_node.receipt): its ages, and the ticks it never got
    taken = missed = 0
    for k in range(1, 8):
        log = (run_dir / f'agent_{k}.log').read_text()
        m = re.search(r'link: (\d+) states taken of ticks (\d+)-(\d+), (\d+) missed; '
                      r'ages in ticks \{([^}]*)\}', log)
        assert m, log[-2000:]
        ages = {int(a): int(n) for a, n in (x.split(': ') for x in m.group(5).split(', '))}
        assert ages.get(3, 0) >= int(m.group(1)) - 3 and set(ages) <= {0, 1, 2, 3}, (k, ages)
        taken, missed = taken + int(m.group(1)), missed + int(m.group(4))
    lo, hi = binomial_bounds(0.1, taken + missed)
    assert taken + missed > 7 * 300 and lo < missed < hi, (taken, missed, lo, hi)


@pytest.mark.long
def test_scripts_record_kill_agent_and_start_agent_on_a_running_mission(procs, tmp_path):
    """The scripts a user runs beside a mission (one mission for the three, to save time):
    scripts/record joins it, scripts/kill_agent and scripts/start_agent end and restart
    agent 3 of a swarm of three by the launcher's record of its PID."""
    from rosbags.highlevel import AnyReader
    run_dir = tmp_path / 'run'
    # the joined recorder, the kill and the start take about 20 s of wall time: the mission
    # is paced (uncapped, a faster machine ended it before the recorder had joined)
    child = launch(procs, 'launcher', [str(TRIO), '--duration', '50', '--max-speed', '2',
                                       '--no-record'], run_dir)
    wait_for(lambda: len(read_pids(run_dir)) >= 4, 90, "the mission's four processes")
    env = {k: v for k, v in os.environ.items() if k != 'SWARMLIFT_ISOLATION'}  # as a user
    rec = subprocess.Popen([str(ROOT / 'scripts' / 'record'), '--out', str(tmp_path / 'j.mcap'),
                            '--join', str(run_dir)], env=env, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, start_new_session=True)
    time.sleep(5.0)
    old = json.loads((run_dir / 'pids.json').read_text())['agent_3']
    res = subprocess.run([str(ROOT / 'scripts' / 'kill_agent'), '3', '--run-dir', str(run_dir)],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and f'pid {old}' in res.stdout, res.stderr

    from payload_msgs.msg import SimEvent
    # a sim starved on a busy machine counts no silence (exchange.py): the start comes after
    # the loss is declared, else a quick restart can hide the kill from the sim
    wait_for(lambda: (SimEvent.AGENT_LOST, 3) in agent_events(run_dir), 60,
             'the sim to declare agent 3 lost')
    res = subprocess.run([str(ROOT / 'scripts' / 'start_agent'), '3', '--run-dir',
                          str(run_dir)], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    new = json.loads((run_dir / 'pids.json').read_text())['agent_3']
    assert new != old
    wait_for(lambda: (SimEvent.AGENT_RECOVERED, 3) in agent_events(run_dir), 60,
             'agent 3 back in the swarm')
    time.sleep(1.0)
    os.killpg(rec.pid, signal.SIGINT)
    out, _ = rec.communicate(timeout=60)
    assert rec.returncode == 0, out
    finish(child, 600)
    kinds = [(e['kind'], e['agent']) for e in run_summary(run_dir)['events'] if e['kind'] < 3]
    assert kinds == [(1, 3), (2, 3)]
    with AnyReader([tmp_path / 'j.mcap']) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
    assert counts.get('/payload/state', 0) > 50 and counts.get('/agent_3/cmd', 0) > 50, counts


@pytest.mark.parametrize('law', ['robust', 'RaisesAfterOne'])
def test_a_users_law_flies_the_distributed_run_as_the_in_process_run(procs, tmp_path, law):
    """The robust law, and a law from a file of the user's, given with --law, on multirotors
    with noisy estimates, measured neighbours and late, lossy links: the lock-step distributed
    run is the in-process run bit for bit; the robust law's on the MuJoCo engine (its rigid
    vehicles on their rotors), the user's on the lumped one. The user's law raises from 1 s on:
    each agent says so in one line of its log and sends nothing, the sim declares it lost at
    that tick, as the in-process run does."""
    spec = law if law == 'robust' else f'{ROOT / "tests/helpers/laws.py"}:{law}'
    # the neighbours measured, with noise of their own, and in sight (the trio's are 8.7 m apart)
    scen = _real_vehicles_and_links(tmp_path, TRIO, 'trio_real',
                                    ', neighbours: measured, relative_noise: 0.1')
    scen.write_text(scen.read_text() + 'control: {sensing_radius: 10.0}\n' +
                    ('physics: {engine: mujoco}\n' if law == 'robust' else ''))
    run_dir = tmp_path / 'run'
    seconds = 3.0
    finish(launch(procs, 'launcher', [str(scen), '--duration', str(seconds), '--law', spec],
                  run_dir), 300)
    got = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(scenario.with_law(scenario.load(scen), spec), duration=seconds).traj
    for key in ('r_P', 'R', 'r_a', 'tensions', 'lost'):
        assert np.array_equal(got[key], ref[key]), key
    engine = 'mujoco physics at 1 ms' if law == 'robust' else 'lumped physics at 0.25 ms'
    assert engine in (run_dir / 'sim.log').read_text()
    if law == 'RaisesAfterOne':
        assert got['lost'][-1].all()
        log = (run_dir / 'agent_1.log').read_text()
        assert 'raised RuntimeError: this law gives up at 1 s' in log, log[-2000:]


def test_a_delivery_from_the_ground_flies_the_distributed_run_as_the_in_process_run(
        procs, tmp_path):
    """The shipped delivery, from the landed start through the climb and the lift to the move
    off the ground: the agents learn the delivery from /mission alone, and the lock-step run is
    the in-process run bit for bit. Agent 3's process is then killed as the payload leaves the
    ground: it is declared lost, and the six lift the payload on; the sim's summary carries
    the delivery's report."""
    sc = shipped.load_scenario('delivery')
    kill = 14.0   # just off the ground
    run_dir = tmp_path / 'run'
    seconds = 22.0
    finish(launch(procs, 'launcher', ['delivery', '--duration', str(seconds),
                                      '--kill-agent', '3', str(kill)], run_dir), 300)
    got = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(sc, duration=seconds).traj
    before = ref['t'] < kill
    for key in ('r_P', 'R', 'r_a', 'tensions', 'p', 'lost'):
        assert np.array_equal(got[key][before], ref[key][before]), key
    assert got['lost'][-1].tolist() == [False, False, True, False, False, False, False]
    assert got['r_P'][-1, 2] > sc.mission.rest_height + 1.0   # the six lifted it
    report = run_summary(run_dir)['delivery']
    assert report['lift_peak_tension_ratio'] < 2.0
    # the bag says the same, with the scenario it carries
    res = subprocess.run([str(ROOT / 'scripts' / 'summary'), str(run_dir)], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    ratio = float(re.search(r'lift-off peak tension / share +([\d.]+)', res.stdout).group(1))
    assert ratio == pytest.approx(report['lift_peak_tension_ratio'], abs=0.01)
