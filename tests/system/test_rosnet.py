"""Nodes started by hand (scripts/rosnet, scripts/sim_node, agent_node, recorder), each in a
process tree of its own, as from separate terminals, with the environment a user's shell has
(not the suite's isolation mark): they find each other only through the network that
``rosnet up`` holds."""

import json
import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from helpers.runs import TRIO, agent_events, sim_time_of

from conftest import agent_ticks
from swarmlift import inprocess, scenario
from swarmlift_bags.bag import is_finished
from swarmlift_sandbox import isolation, rosnet

ROOT = pathlib.Path(__file__).resolve().parents[2]
SCRIPTS = ROOT / 'scripts'
NOMINAL = ROOT / 'swarmlift/scenarios/nominal.yaml'

pytestmark = pytest.mark.slow


class Terminals:
    """Scripts started as a user starts them in terminals of their own."""

    def __init__(self, tmp: pathlib.Path) -> None:
        self.tmp = tmp
        self.env = {k: v for k, v in os.environ.items()
                    if k not in (isolation.MARK, isolation.JOINED)}
        self.env[isolation.NETWORK_HOME] = str(tmp / 'rosnet')
        self.env['SWARMLIFT_RUNS'] = str(tmp / 'runs')
        self.started: dict[str, subprocess.Popen] = {}

    def run(self, *argv: str, timeout: float = 60) -> subprocess.CompletedProcess:
        return subprocess.run([str(SCRIPTS / argv[0]), *argv[1:]], env=self.env, text=True,
                              capture_output=True, timeout=timeout, cwd=self.tmp)

    def start(self, name: str, *argv: str) -> subprocess.Popen:
        log = open(self.tmp / f'{name}.log', 'w')
        cmd = [str(SCRIPTS / argv[0])] if not argv[0].endswith('.py') else \
            [str(SCRIPTS / 'rosnet'), 'shell', '--', sys.executable, argv[0]]
        p = subprocess.Popen([*cmd, *argv[1:]], env=self.env, stdout=log,
                             stderr=subprocess.STDOUT, start_new_session=True, cwd=self.tmp)
        log.close()
        self.started[name] = p
        return p

    def log(self, name: str) -> str:
        return (self.tmp / f'{name}.log').read_text()

    def wait_for(self, what, timeout: float, why: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            got = what()
            if got:
                return got
            time.sleep(0.1)
        raise AssertionError(f'{why} not within {timeout} s; logs: ' + ' | '.join(
            f'{n}: {self.log(n)[-600:]}' for n in self.started))

    def ctrl_c(self, name: str, timeout: float = 20) -> int:
        p = self.started[name]
        os.killpg(p.pid, signal.SIGINT)  # what Ctrl-C in its terminal does
        return p.wait(timeout=timeout)

    def stop_everything(self) -> None:
        self.run('rosnet', 'down')
        for p in self.started.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


@pytest.fixture
def terminals(tmp_path):
    t = Terminals(tmp_path)
    yield t
    t.stop_everything()


def net_namespace_of(t: Terminals) -> str:
    out = t.run('rosnet', 'shell', '--', 'readlink', '/proc/self/ns/net')
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


# A recorder that reports but does not progress holds a lock-step sim for recorder_stall
# (10 s) at most, so the sim started by hand here ends in its time whatever the recorder does.
def test_a_mission_of_nodes_started_by_hand_flies_the_in_process_run(terminals, tmp_path):
    t = terminals
    up = t.run('rosnet', 'up')
    assert up.returncode == 0, up.stdout + up.stderr
    net = rosnet.Network(**{k: v for k, v in json.loads(
        (tmp_path / 'rosnet/rosnet.json').read_text()).items()})
    assert net_namespace_of(t) == net.namespaces['net']
    run_dir = tmp_path / 'run'
    t.start('recorder', 'recorder', '--out', str(tmp_path / 'hand.mcap'), '--swarm-size', '7',
            '--scenario', str(NOMINAL))
    t.start('sim', 'sim_node', str(NOMINAL), '--duration', '3', '--wait-for-recorder',
            '--run-dir', str(run_dir))
    for k in range(1, 8):
        if k == 5:  # the sim says whom it still waits for
            t.wait_for(lambda: 'waiting for agents 5, 6, 7' in t.log('sim'), 120,
                       'the waiting line')
        t.start(f'agent_{k}', 'agent_node', str(k), '--scenario', str(NOMINAL),
                '--cmd-subscribers', '2')
    assert t.started['sim'].wait(timeout=240) == 0, t.log('sim')
    assert 'all 7 agents are in: flying' in t.log('sim')
    assert '--- run summary: nominal' in t.log('sim')
    # the distributed run of hand-started nodes is the in-process run, bit for bit
    dist = np.load(run_dir / 'trajectory.npz')
    ref = inprocess.run(scenario.load(NOMINAL), duration=3.0).traj
    for key in ('r_P', 'R', 'w', 'r_a', 'nodes', 'tensions', 'p'):
        assert np.array_equal(dist[key], ref[key]), key
    status = t.run('rosnet', 'status')
    assert status.returncode == 0
    for name in ('/agent_3/agent', '/recorder', 'by_hand agent 7', 'swarmlift_bags.recorder',
                 '/agent_7/cmd  [payload_msgs/msg/AgentCommand]  1 publishers, 1 subscribers'):
        assert name in status.stdout, status.stdout
    # Ctrl-C on the recorder finishes its bag: every command of every tick from tick 0 on
    assert t.ctrl_c('recorder') == 0, t.log('recorder')
    assert is_finished(tmp_path / 'hand.mcap')
    ticks = agent_ticks(tmp_path / 'hand.mcap')
    # a tick twice is the sim's resend of the state it waits for, and the agent's answer to it
    # again (an agent whose first command waits for the recorder's match answers a tick twice)
    assert {k: sorted(set(ticks.get(f'/agent_{k}/cmd', []))) for k in range(1, 8)} == \
        {k: list(range(301)) for k in range(1, 8)}, {t: len(v) for t, v in ticks.items()}
    assert all(got == sorted(got) for got in ticks.values())
    summary = t.run('summary', str(tmp_path / 'hand.mcap'))
    assert summary.returncode == 0 and 'final payload position error' in summary.stdout, \
        summary.stdout + summary.stderr
    # down: every process in the network ends, then the network with its namespace
    members = {pid for pid, _ in net.members()}
    assert {p.pid for n, p in t.started.items() if n.startswith('agent_')} <= members
    down = t.run('rosnet', 'down')
    assert down.returncode == 0, down.stdout + down.stderr
    assert 'rosnet: down' in down.stdout
    for name, p in t.started.items():   # the agents, still waiting for states, interrupted
        assert p.wait(timeout=5) == (130 if name.startswith('agent_') else 0), \
            (name, t.log(name))
    assert not net.alive() and not net.members()
    assert not (tmp_path / 'rosnet/rosnet.json').exists()
    assert list((tmp_path / 'rosnet').iterdir()) == []   # holder.log too: nothing left
    assert not any(os.readlink(f'/proc/{pid}/ns/net') == net.namespaces['net']
                   for pid in map(int, filter(str.isdigit, os.listdir('/proc')))
                   if os.path.exists(f'/proc/{pid}/ns/net'))


@pytest.mark.long
def test_ctrl_c_on_an_agent_and_an_own_node_in_its_place(terminals, tmp_path):
    t = terminals
    assert t.run('rosnet', 'up').returncode == 0
    from payload_msgs.msg import SimEvent
    lost, back = (SimEvent.AGENT_LOST, 3), (SimEvent.AGENT_RECOVERED, 3)
    run_dir = tmp_path / 'run'
    # 30 s of real time: the steps below take 15-20 s after the sim flies
    t.start('sim', 'sim_node', str(TRIO), '--realtime', '--duration', '30', '--run-dir',
            str(run_dir))
    for k in range(1, 4):
        t.start(f'agent_{k}', 'agent_node', str(k), '--scenario', str(TRIO))
    t.wait_for(lambda: 'flying' in t.log('sim'), 120, 'the sim flying')
    time.sleep(2.0)
    # Ctrl-C on agent 3's terminal: it ends cleanly, the sim declares it lost
    assert t.ctrl_c('agent_3') == 130, t.log('agent_3')
    t.wait_for(lambda: lost in agent_events(run_dir), 10, 'agent 3 lost')
    # the same script again: agent 3 answers again
    t.start('agent_3', 'agent_node', '3', '--scenario', str(TRIO))
    t.wait_for(lambda: back in agent_events(run_dir), 30, 'agent 3 recovered')
    assert t.ctrl_c('agent_3') == 130
    t.wait_for(lambda: agent_events(run_dir).count(lost) == 2, 10, 'agent 3 lost again')
    # a node of one's own takes its place (the lock went with the loss) ...
    # its hover force is the law's gravity share of a swarm of three (the example's is seven's)
    lift = str((20.0 / 3 + 1.3 + 2 * 0.003) * 9.8)
    t.start('hover', str(ROOT / 'docs/examples/hover_agent.py'), '3', '--hover-force', lift)
    t.wait_for(lambda: agent_events(run_dir).count(back) == 2, 30, 'the hover node taken')
    # ... and a second publisher on the same topic is refused while the first is in place
    t.start('intruder', str(ROOT / 'docs/examples/hover_agent.py'), '3', '--hover-force', lift)
    t.wait_for(lambda: 'hovering in place of agent 3' in t.log('intruder'), 30, 'intruder up')
    assert t.started['sim'].wait(timeout=120) == 0, t.log('sim')
    data = json.loads((run_dir / 'summary.json').read_text())
    assert data['rejected_by_reason'].get('foreign publisher', 0) > 0, data['rejected_by_reason']
    # the hover node was never lost
    assert [e for e in agent_events(run_dir) if e[1] == 3] == [lost, back] * 2
    assert t.run('rosnet', 'down').returncode == 0


def test_without_a_network_every_script_makes_its_own(terminals, tmp_path):
    t = terminals
    assert t.run('rosnet', 'status').returncode == 3
    assert 'no network is up' in t.run('rosnet', 'shell', '--', 'true').stderr
    rec = t.run('recorder', '--out', str(tmp_path / 'x.mcap'))
    assert rec.returncode == 2 and 'no running mission' in rec.stderr
    # two programs at once (a freed namespace's inode number may come back)
    probe = [sys.executable, '-c', 'from swarmlift_sandbox import isolation; '
             'isolation.ensure_isolated(); import os, time; '
             'print(os.readlink("/proc/self/ns/net"), flush=True); time.sleep(2)']

    def where() -> list[str]:
        ps = [subprocess.Popen(probe, env=t.env, stdout=subprocess.PIPE, text=True)
              for _ in range(2)]
        outs = [p.communicate(timeout=60)[0].strip() for p in ps]
        assert all(p.returncode == 0 for p in ps)
        return outs

    a, b = where()
    assert a != b  # a namespace each
    assert t.run('rosnet', 'up').returncode == 0
    net = rosnet.Network(**json.loads((tmp_path / 'rosnet/rosnet.json').read_text()))
    assert where() == [net.namespaces['net']] * 2
    assert t.run('rosnet', 'up').stdout.startswith('rosnet: already up')
    assert t.run('rosnet', 'down').returncode == 0
    a, b = where()
    assert a != b
    # a record left by a holder that died is no network
    (tmp_path / 'rosnet').mkdir(exist_ok=True)
    (tmp_path / 'rosnet/rosnet.json').write_text(json.dumps(
        {'pid': 999999, 'namespaces': isolation.namespaces(), 'ros': {}, 'started': 0}))
    assert t.run('rosnet', 'status').returncode == 3


def test_run_mission_runs_inside_a_network_that_is_up(terminals, tmp_path):
    t = terminals
    assert t.run('rosnet', 'up').returncode == 0
    net = rosnet.Network(**json.loads((tmp_path / 'rosnet/rosnet.json').read_text()))
    run_dir = tmp_path / 'run'
    # paced: the steps below start scripts of their own, which an uncapped mission beside them
    # slows, and its 150 s are then wall s enough for them on any machine
    t.start('mission', 'run_mission', str(TRIO), '--duration', '150', '--max-speed', '1',
            '--no-record', '--run-dir', str(run_dir))
    t.wait_for(lambda: (run_dir / 'pids.json').exists() and
               len(json.loads((run_dir / 'pids.json').read_text())) == 4, 120, 'the mission')
    pids = json.loads((run_dir / 'pids.json').read_text())
    assert set(pids.values()) <= {pid for pid, _ in net.members()}
    # a process that is up may not be a node in the graph yet (a busy machine imports slowly):
    # the sim flies once it has matched every agent, and each status takes seconds to settle
    t.wait_for(lambda: sim_time_of(run_dir) > 0.5, 120, 'the mission flying')
    def every_node_listed() -> bool:   # one status a try: each takes seconds to settle
        listed = t.run('rosnet', 'status').stdout
        return all(n in listed for n in ('/sim', '/agent_1/agent', '/agent_3/agent'))
    t.wait_for(every_node_listed, 120, 'every node in rosnet status')
    # one mission at a time per network
    second = t.run('run_mission', str(NOMINAL), '--duration', '1', '--no-record')
    assert second.returncode == 2 and 'a sim already runs' in second.stderr, second.stderr
    # Ctrl-C on the mission's terminal ends it, and the network stays up
    assert t.ctrl_c('mission', timeout=60) == 130, t.log('mission')
    assert 'interrupted' in t.log('mission')
    assert t.run('rosnet', 'status').returncode == 0
    assert t.run('rosnet', 'down').returncode == 0
