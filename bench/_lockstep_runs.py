"""The system runs of the lock-step benchmark: one mission, its rate, CPU or tick profile.

Each runs the nominal mission with n agents through the launcher (or another checkout's
scripts/run_mission, for a before and after in one run). Used by ``bench/bench_lockstep.py``.
"""

import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from _mission import ROOT, launcher, nominal_with, proc_cpu

sys.path.insert(0, str(ROOT / 'tests'))
from workspace_env import without_workspace

from swarmlift_ros.scenarios import load_scenario


def rss_mb(pid):
    for line in pathlib.Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS'):
            return int(line.split()[1]) / 1024
    return float('nan')


def other_tree_env(tree: pathlib.Path) -> dict:
    """This environment for another checkout: this checkout's venv becomes the other's (its
    libraries are on LD_LIBRARY_PATH), the rest of this checkout's workspace goes; the other
    checkout's scripts source their own."""
    return without_workspace(ROOT, ROOT / '.venv', tree / '.venv')


def system(n, duration, clock_rate=10.0, tree=None, extra=()):
    """Run the nominal mission with n agents (of another checkout ``tree``: through its
    scripts/run_mission); return (rtf, max agent RSS MB, final error)."""
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        cmd = launcher(nominal_with(tmp, n), duration, run_dir, '--no-record', '--clock-rate',
                       str(clock_rate), *extra)
        env = None
        if tree is not None:
            cmd = [str(tree / 'scripts' / 'run_mission'), *cmd[3:]]
            env = other_tree_env(tree)
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True, env=env)
        rss = []
        while proc.poll() is None:
            time.sleep(1.0)
            try:
                pids = json.loads((run_dir / 'pids.json').read_text())
                rss += [rss_mb(p) for name, p in pids.items() if name.startswith('agent_')]
            except (OSError, ValueError):
                pass
        out = proc.stdout.read()
        if proc.returncode != 0:
            raise RuntimeError(out)
        s = json.loads((run_dir / 'summary.json').read_text())['summary']
        return s['real_time_factor'], max(rss) if rss else float('nan'), \
            s['final_position_error']


def system_cpu(n, duration, window=(0.3, 0.9)):
    """One system run (the defaults, no recorder, /clock at 100 Hz for the launcher's sim
    time): between the sim times ``window`` (fractions of ``duration``) as the launcher reports
    them in status.json, the CPU seconds of the sim, of all agents and of the launcher (every
    thread of each, /proc), the wall seconds and the ticks. Returns a dict of those."""
    period = load_scenario('nominal').control_period
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        cmd = launcher(nominal_with(tmp, n), duration, run_dir, '--no-record', '--clock-rate',
                       '100')
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        marks = []   # (sim time, wall, sim cpu, agents cpu, launcher cpu) at the window's ends
        while proc.poll() is None and len(marks) < 2:
            time.sleep(0.02)
            try:
                t = json.loads((run_dir / 'status.json').read_text())['sim_time']
                pids = json.loads((run_dir / 'pids.json').read_text())
            except (OSError, ValueError, KeyError):
                continue
            if 'sim' not in pids:   # not written yet, or emptied at the end
                continue
            if t >= window[len(marks)] * duration:
                agents = [p for name, p in pids.items() if name.startswith('agent_')]
                marks.append((t, time.monotonic(), proc_cpu([pids['sim']]), proc_cpu(agents),
                              proc_cpu([proc.pid])))
        out = proc.communicate()[0]
        if proc.returncode != 0:
            raise RuntimeError(out)
    # the launcher writes its status twice a wall second at most: a short run may end first
    if len(marks) < 2 or marks[1][0] <= marks[0][0]:
        raise SystemExit(f'bench_lockstep --cpu: {duration:g} s of sim gave no window between '
                         'two statuses of the launcher: give a longer --duration')
    (t0, w0, *c0), (t1, w1, *c1) = marks
    sim, agents, launch = (b - a for a, b in zip(c0, c1, strict=True))
    return dict(ticks=(t1 - t0) / period, wall=w1 - w0, sim=sim, agents=agents,
                launcher=launch)


def profiled(n, duration, path, scheduling, tree=None, scenario=None):
    """One system run with SWARMLIFT_TICK_PROFILE=1: (ticks/s, the sim's us per tick by stage,
    the agents' mean us per tick by stage, the context switches per tick of the sim's and of
    the mean agent's tick thread ('voluntary / involuntary')). ``tree``: another checkout's
    run; ``scenario``: a file instead of the nominal mission with n agents."""
    from swarmlift_ros import tickprofile
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = pathlib.Path(tmp) / 'run'
        cmd = launcher(scenario or nominal_with(tmp, n), duration, run_dir, '--no-record',
                       '--tick-path', path, '--scheduling', scheduling)
        env = os.environ if tree is None else other_tree_env(tree)
        if tree is not None:
            cmd = [str(tree / 'scripts' / 'run_mission'), *cmd[3:]]
        out = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                             env=dict(env, **{tickprofile.ENV: '1'}))
        if out.returncode != 0:
            raise RuntimeError(out.stdout)
        rtf = json.loads((run_dir / 'summary.json').read_text())['summary']['real_time_factor']
        sim = tickprofile.parse((run_dir / 'sim.log').read_text())
        agents = [tickprofile.parse((run_dir / f'agent_{k}.log').read_text())
                  for k in range(1, n + 1)]
    mean = {key: statistics.mean(a['us_per_tick'].get(key, 0.0) for a in agents)
            for key in agents[0]['us_per_tick']}

    def switches(profiles):
        return ' / '.join(f"{statistics.mean(p['switches_per_tick'][kind] for p in profiles):.1f}"
                          for kind in ('voluntary', 'involuntary'))
    return 100 * rtf, sim['us_per_tick'], mean, (switches([sim]), switches(agents))
