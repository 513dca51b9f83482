"""Lock-step benchmark: the real-time factor of the distributed system at 100 Hz control for
n agents, next to the floor of the machine measured in the same run, and the RSS of the agent
processes.

The floor is the best round trip Python has on this machine (a raw wait-set
ping-pong): a hub sends one state-sized AgentState as bytes to each of
n echo processes and waits for all n replies, every side waiting with swarmlift_ros.waitset and
no executor. The system runs with its default tick path ('fast': the same wait, and
swarmlift_ros.wire's codec) and with the typed fallback ('--tick-path typed': rclpy's executor
and serialization), so the shares say what the system adds to the floor: physics, sensing, the
law, the checks, the seals, /mission and /clock. Both run under SCHED_OTHER, the default; the
fast path also runs with ``--scheduling batch`` (SCHED_BATCH, swarmlift_ros.process.
set_scheduling), and the floor under both policies; the shares are of the faster, SCHED_BATCH
floor. ``--scheduling-cost`` compares the two policies idle and under load.
On two cores one measurement moves by 10-20 % from run to run, and the machine's speed drifts
over minutes, so floor and system runs alternate ``--repeats`` times: each system run is
divided by the floor measured just before it, and the share is the median of those ratios
(with their range); the rates are medians. The floor runs as many rounds as the system runs
ticks (short windows scattered far more).

    scripts/bench_lockstep [--sizes 7 15 30] [--duration S] [--repeats R] [--full]
                           [--compare-tree OTHER_CHECKOUT] [--auth-cost] [--stages]
                           [--scheduling-cost] [--cpu]

``--cpu`` measures what a round and a tick cost the whole machine: the CPU of every process
of the floor (the hub, all its threads, and the n echoes) per round, and of the system's sim
and agents (all their threads, the middleware's too, from /proc) per tick over the middle of
a mission, with how many of the two cores each keeps busy. Where both keep the cores busy,
the share of the floor the system can reach is the floor's CPU per round over the system's
per tick.

``--stages`` measures where the time goes instead: one run per n and tick path with
SWARMLIFT_TICK_PROFILE=1 (swarmlift_ros.tickprofile), the CPU of each stage per tick.

``--auth-cost`` measures only what the seals of swarmlift_sandbox.auth cost: the system sealed (the
default) and unsealed (--no-auth), alternating.

With ``--compare-tree`` every repeat also runs the system (its defaults) of another checkout
(with its own scripts/setup done), right after this one's, in the same namespace: a before and
after of a change in one run, as the median of the per-repeat ratios this / other.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

from _mission import ROOT, cpu_hogs, launcher, machine, nominal_with, proc_cpu

sys.path.insert(0, str(ROOT / 'tests'))
from workspace_env import without_workspace  # noqa: E402

from swarmlift_ros.scenarios import load_scenario
from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import ChildProcesses  # noqa: E402

STALL = 5.0  # wall s: a floor round without every reply by then is stalled


class Stalled(RuntimeError):
    """A floor round did not get every reply within STALL (the measurement is void)."""


def floor(n, rounds=2000, scheduling='normal', cpu=None):
    """Rounds per second of hub -> n echo processes -> hub with the machine's best Python
    round trip (the raw wait-set ping-pong): serialized bytes of a sealed
    2-neighbour AgentState out, a command's bytes back, both sides waiting with
    swarmlift_ros.waitset (no executor), every process (the hub's threads: for this round
    trip) under ``scheduling`` (swarmlift_ros.process.set_scheduling). Raises Stalled when a
    round gets no reply from some echo within STALL. With a dict ``cpu``, it gets the CPU
    seconds of the measured rounds ('cpu': this process's, all threads, and the echoes') and
    their wall seconds ('wall')."""
    import rclpy
    from rclpy.serialization import serialize_message

    from payload_msgs.msg import AgentCommand, AgentState, NeighbourState
    from swarmlift_ros import qos
    from swarmlift_ros.process import set_scheduling
    from swarmlift_ros.waitset import TickWait
    batch = ['--batch'] if scheduling == 'batch' else []
    with ChildProcesses() as procs:
        for k in range(1, n + 1):
            procs.start(f'echo_{k}', [sys.executable, str(ROOT / 'tests/helpers/echo_agent.py'),
                                      str(k), '--raw', *batch])
        set_scheduling(scheduling)   # the hub's threads started from here on inherit it
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        node = qos.LeanNode('hub', context=ctx)
        got = [0]
        pubs = [node.create_publisher(AgentState, f'/agent_{k}/state', qos.STATE_WRITER)
                for k in range(1, n + 1)]
        subs = [node.create_subscription(AgentCommand, f'/agent_{k}/cmd', lambda m: None,
                                         qos.COMMAND, raw=True) for k in range(1, n + 1)]

        def count(data, info):
            got[0] += 1

        wait = TickWait(ctx, [(sub, count) for sub in subs])
        deadline = time.monotonic() + 60
        while any(p.get_subscription_count() == 0 for p in pubs) or any(
                node.count_publishers(f'/agent_{k}/cmd') == 0 for k in range(1, n + 1)):
            time.sleep(0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('echo processes did not appear')
        time.sleep(1.0)   # the graph shows an endpoint a little before every peer matched it
        template = AgentState()
        template.neighbours = [NeighbourState(), NeighbourState()]
        state = serialize_message(template)
        t0 = None
        echoes = [child.pid for child in procs.children.values()]
        try:
            for tick in range(rounds + 50):
                if tick == 50:
                    t0 = time.perf_counter()
                    cpu0 = time.process_time() + proc_cpu(echoes)
                got[0] = 0
                for p in pubs:
                    p.publish(state)
                stall = time.monotonic() + STALL
                while got[0] < n:
                    wait.spin_once(1.0)
                    if time.monotonic() > stall:
                        raise Stalled(f'floor({n}) round {tick}: {n - got[0]} of {n} replies '
                                      f'missing after {STALL} s')
            wall = time.perf_counter() - t0
            if cpu is not None:
                cpu.update(cpu=time.process_time() + proc_cpu(echoes) - cpu0, wall=wall)
            rate = rounds / wall
        finally:
            wait.destroy()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            set_scheduling('normal')
    return rate


def measured_floor(n, rounds, tries=3, scheduling='normal', cpu=None):
    """floor(n, rounds, scheduling, cpu), measured again (and said on stderr) when a round
    stalls."""
    for _ in range(tries - 1):
        try:
            return floor(n, rounds, scheduling, cpu)
        except Stalled as exc:
            print(f'{exc}: measured again', file=sys.stderr, flush=True)
    return floor(n, rounds, scheduling, cpu)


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


def cpu_budget(args):
    """The CPU of a floor round and of a system tick, alternating, as medians of repeats."""
    print('CPU of every thread of every process (/proc; the floor: the hub and the n echoes; '
          'the system: the sim and the n agents, and apart the launcher), per round or tick, '
          'in the middle of each run; cores busy = CPU / wall')
    print('| n | floor (rounds/s) | floor CPU per round (us) | floor cores busy | system, fast '
          'tick path (ticks/s) | system CPU per tick (us): sim + agents = all | cores busy | '
          'launcher per tick (us) | measured share | floor CPU / system CPU |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    ticks = int(round(args.duration / load_scenario('nominal').control_period))
    med = statistics.median
    for n in args.sizes:
        rows = []
        for i in range(args.repeats):
            f = {}
            measured_floor(n, ticks, cpu=f)
            s = system_cpu(n, args.duration)
            rows.append(dict(
                floor_rate=ticks / f['wall'], floor_us=1e6 * f['cpu'] / ticks,
                floor_busy=f['cpu'] / f['wall'], rate=s['ticks'] / s['wall'],
                sim_us=1e6 * s['sim'] / s['ticks'], agents_us=1e6 * s['agents'] / s['ticks'],
                busy=(s['sim'] + s['agents']) / s['wall'],
                launcher_us=1e6 * s['launcher'] / s['ticks']))
            r = rows[-1]
            print(f'bench_lockstep --cpu: n = {n}, repeat {i + 1}/{args.repeats}: floor '
                  f'{r["floor_rate"]:.0f} rounds/s at {r["floor_us"]:.0f} us, system '
                  f'{r["rate"]:.0f} ticks/s at {r["sim_us"] + r["agents_us"]:.0f} us',
                  file=sys.stderr, flush=True)

        def m(key, rows=rows):
            return med(r[key] for r in rows)
        every = [r['sim_us'] + r['agents_us'] for r in rows]
        shares = [r['rate'] / r['floor_rate'] for r in rows]
        bounds = [r['floor_us'] / (r['sim_us'] + r['agents_us']) for r in rows]
        print(f'| {n} | {m("floor_rate"):.0f} | {m("floor_us"):.0f} | {m("floor_busy"):.2f} | '
              f'{m("rate"):.0f} | {m("sim_us"):.0f} + {m("agents_us"):.0f} = {med(every):.0f} '
              f'| {m("busy"):.2f} | {m("launcher_us"):.0f} | {med(shares):.2f} '
              f'({min(shares):.2f}-{max(shares):.2f}) | {med(bounds):.2f} '
              f'({min(bounds):.2f}-{max(bounds):.2f}) |', flush=True)


def share(rates, base):
    """'median rate | median of the per-repeat ratios rate / floor (their range)'."""
    ratios = [r / q for r, q in zip(rates, base, strict=True)]
    return (f'{statistics.median(rates):.0f} | {statistics.median(ratios):.2f} '
            f'({min(ratios):.2f}-{max(ratios):.2f})')


def seal_costs(rounds=20000):
    """(us per seal, us per check, us per HMAC-SHA256 of the same bytes) in this process, of a
    2-neighbour AgentState's bytes as the fast tick path sends them (swarmlift_ros.wire), hot:
    a lower bound of the cost in flight, where the code runs cold between two ticks. The HMAC
    (stdlib, a 32-byte key) is what keyed BLAKE2b replaced (docs/security.md)."""
    import hmac
    import timeit

    from swarmlift_ros import wire
    from swarmlift_sandbox import auth
    data = wire.encode_state(5, 0, 'world', 5, 3, (0.0, 0.0, 10.0), (0.0, 0.0, 0.0),
                             [(2, (1.0, 0.0, 10.0), (0.0, 0.0, 0.0)),
                              (4, (0.0, 1.0, 10.0), (0.0, 0.0, 0.0))], [(6.0, 11.0, 10.0)], 9)
    sealer = auth.Sealer(auth.new_secret())
    sealed = sealer.seal('/agent_3/state', data)
    key, body = auth.new_secret(), sealed[:-auth.MAC_SIZE]

    def best(fn):
        return 1e6 * min(timeit.repeat(fn, number=rounds, repeat=5)) / rounds
    return (best(lambda: sealer.seal('/agent_3/state', data)),
            best(lambda: sealer.genuine('/agent_3/state', sealed)),
            best(lambda: hmac.digest(key, body, 'sha256')))


def wait_costs(rounds=2000):
    """(us of CPU per take that finds nothing, per wait with a zero timeout) of
    swarmlift_ros.waitset.TickWait on a subscription nobody publishes to, in this process
    (time.thread_time): why the sim takes what waits before it waits."""
    import rclpy

    from payload_msgs.msg import AgentCommand
    from swarmlift_ros import qos
    from swarmlift_ros.waitset import TickWait
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    node = qos.LeanNode('wait_costs', context=ctx)
    sub = node.create_subscription(AgentCommand, '/nobody/cmd', lambda m: None, qos.COMMAND,
                                   raw=True)
    wait = TickWait(ctx, [(sub, lambda data, info: None)])
    try:
        costs = []
        for step in (wait.poll, lambda: wait.spin_once(0.0)):
            t0 = time.thread_time()
            for _ in range(rounds):
                step()
            costs.append(1e6 * (time.thread_time() - t0) / rounds)
    finally:
        wait.destroy()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return tuple(costs)


def auth_cost(args):
    """Sealed against unsealed ticks/s, alternating, as the median of per-repeat ratios;
    then the seal's own cost per message, and what it makes per tick."""
    extra, check, hmac_us = seal_costs()
    print(f'per message (hot, in this process): a seal costs {extra:.1f} us, a check '
          f'{check:.1f} us (keyed BLAKE2b; an HMAC-SHA256 of the same bytes {hmac_us:.1f} us); '
          f'per tick the sim seals and checks n messages, an agent one each; '
          f'SWARMLIFT_TICK_PROFILE (--stages) shows them cold, in flight')
    print('| n | sealed (ticks/s) | unsealed --no-auth (ticks/s) | sealed / unsealed, median '
          'of repeats (range) | seal work on the tick path, (n + 1) x per-message cost |')
    print('|---|---|---|---|---|')
    for n in args.sizes:
        sealed, unsealed = [], []
        for _ in range(args.repeats):
            sealed.append(100 * system(n, args.duration)[0])
            unsealed.append(100 * system(n, args.duration, extra=('--no-auth',))[0])
        ratios = [a / b for a, b in zip(sealed, unsealed, strict=True)]
        tick_us = 1e6 / statistics.median(sealed)
        budget = (n + 1) * (extra + check)   # the sim's n, then one agent's, in series
        print(f'| {n} | {statistics.median(sealed):.0f} | {statistics.median(unsealed):.0f} | '
              f'{statistics.median(ratios):.3f} ({min(ratios):.3f}-{max(ratios):.3f}) | '
              f'{budget:.0f} us of a {tick_us:.0f} us tick ({100 * budget / tick_us:.1f} %) |',
              flush=True)


def scheduling_cost(args):
    """The fast tick path under SCHED_OTHER (the default) and SCHED_BATCH (--scheduling
    batch), alternating, on the idle machine and with two CPU hogs in this benchmark's own
    session: what the policy gives where the machine is the mission's, and what it costs where
    it is not."""
    print('| n | machine | --scheduling normal (ticks/s) | --scheduling batch (ticks/s) | '
          'batch / normal, median of repeats (range) |')
    print('|---|---|---|---|---|')
    for n in args.sizes:
        for hogs in (0, 2):
            rates = {'normal': [], 'batch': []}
            with cpu_hogs(hogs):
                for _ in range(args.repeats):
                    for policy, got in rates.items():
                        got.append(100 * system(n, args.duration,
                                                extra=('--scheduling', policy))[0])
            ratios = [b / a for a, b in zip(rates['normal'], rates['batch'], strict=True)]
            print(f'| {n} | {"2 CPU hogs" if hogs else "idle"} | '
                  f'{statistics.median(rates["normal"]):.0f} | '
                  f'{statistics.median(rates["batch"]):.0f} | {statistics.median(ratios):.2f} '
                  f'({min(ratios):.2f}-{max(ratios):.2f}) |', flush=True)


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


FEATURES = {   # each new model alone, on the nominal mission (docs/vehicles.md)
    'multirotor': 'vehicle: {model: multirotor}',
    'noise': 'estimate: {position_noise: 0.1, velocity_noise: 0.05, position_bias_walk: 0.02}',
    'links': 'links: {state_latency: 0.02, command_latency: 0.02, state_loss: 0.01, '
             'command_loss: 0.01}',
}


def stages_against(args):
    """The sim's and the mean agent's CPU per tick, this checkout against another (its
    defaults, alternating), then with each new model on."""
    print(f'CPU per tick of the sim and of the mean agent (their own tick threads), fast tick '
          f'path, this checkout / {args.compare_tree}, {args.repeats} alternating repeats: '
          'medians (range of the per-repeat ratios)')
    print('| n | sim, this (us) | sim, other (us) | sim ratio | agent, this (us) | '
          'agent, other (us) | agent ratio |')
    print('|---|---|---|---|---|---|---|')
    for n in args.sizes:
        rows = []
        for _ in range(args.repeats):
            mine = profiled(n, args.duration, 'fast', 'normal')
            theirs = profiled(n, args.duration, 'fast', 'normal', tree=args.compare_tree)
            rows.append([sum(mine[1].values()), sum(theirs[1].values()),
                         sum(mine[2].values()), sum(theirs[2].values())])
        sim = [a / b for a, b, _, _ in rows]
        agent = [c / d for _, _, c, d in rows]
        med = [statistics.median(col) for col in zip(*rows, strict=True)]
        print(f'| {n} | {med[0]:.0f} | {med[1]:.0f} | {statistics.median(sim):.3f} '
              f'({min(sim):.3f}-{max(sim):.3f}) | {med[2]:.0f} | {med[3]:.0f} | '
              f'{statistics.median(agent):.3f} ({min(agent):.3f}-{max(agent):.3f}) |',
              flush=True)
    print('\neach new model on, this checkout, against its defaults (same repeats):')
    print('| n | model | sim (us) | sim ratio | agent (us) | agent ratio |')
    print('|---|---|---|---|---|---|')
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as tmp:
            files = {}
            for name, text in FEATURES.items():
                files[name] = pathlib.Path(tmp) / f'{name}.yaml'
                files[name].write_text(f'extends: {nominal_with(tmp, n)}\nname: {name}\n{text}\n')
            for name, scen in files.items():
                rows = []
                for _ in range(args.repeats):
                    base = profiled(n, args.duration, 'fast', 'normal')
                    on = profiled(n, args.duration, 'fast', 'normal', scenario=scen)
                    rows.append([sum(on[1].values()), sum(base[1].values()),
                                 sum(on[2].values()), sum(base[2].values())])
                sim = statistics.median(a / b for a, b, _, _ in rows)
                agent = statistics.median(c / d for _, _, c, d in rows)
                print(f'| {n} | {name} | {statistics.median(r[0] for r in rows):.0f} | '
                      f'{sim:.3f} | {statistics.median(r[2] for r in rows):.0f} | '
                      f'{agent:.3f} |', flush=True)


def stages(args):
    """Where a tick's CPU goes: each stage of the sim and of the mean agent, per tick."""
    if args.compare_tree:
        return stages_against(args)
    print("CPU time of each process's own thread per tick (time.thread_time: time spent "
          'descheduled is not counted), one profiled run per n and tick path '
          '(SWARMLIFT_TICK_PROFILE=1)')
    take, wait = wait_costs()
    print(f'TickWait in this process, nothing to take: a take costs {take:.1f} us of CPU, a '
          f'wait with a zero timeout {wait:.1f} us')
    for n in args.sizes:
        for path, scheduling in (('fast', 'normal'), ('fast', 'batch'), ('typed', 'normal')):
            rate, sim, agent, switches = profiled(n, args.duration, path, scheduling)
            print(f'\nn = {n}, {path} tick path, {scheduling} scheduling: {rate:.0f} ticks/s; '
                  f'per tick the sim {sum(sim.values()):.0f} us, each agent '
                  f'{sum(agent.values()):.0f} us (all agents {n * sum(agent.values()):.0f} us '
                  f'on two cores); context switches per tick (voluntary / involuntary): the '
                  f'sim {switches[0]}, an agent (mean) {switches[1]}')
            print('| process | ' + ' | '.join(f'{k} (us)' for k in sim) + ' |')
            print('|---|' + '---|' * len(sim))
            print('| sim | ' + ' | '.join(f'{v:.0f}' for v in sim.values()) + ' |')
            print('| process | ' + ' | '.join(f'{k} (us)' for k in agent) + ' |')
            print('|---|' + '---|' * len(agent))
            print('| agent (mean) | ' + ' | '.join(f'{v:.0f}' for v in agent.values()) + ' |',
                  flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--sizes', type=int, nargs='+', default=[7, 15, 30])
    ap.add_argument('--duration', type=float, default=20.0, help='sim s per system run')
    ap.add_argument('--repeats', type=int, default=5, help='alternating measurements per n')
    ap.add_argument('--full', action='store_true',
                    help='the largest n also runs the whole 150 s mission once')
    ap.add_argument('--compare-tree', type=pathlib.Path, metavar='CHECKOUT',
                    help='also run the system of this other checkout in every repeat')
    ap.add_argument('--stages', action='store_true',
                    help='only where the time goes: one profiled system run per n and tick '
                    'path, the CPU of each stage of the sim and of the mean agent per tick')
    ap.add_argument('--scheduling-cost', action='store_true',
                    help='only what --scheduling batch gives and costs: the fast tick path '
                    'under both policies, alternating, idle and with two CPU hogs')
    ap.add_argument('--cpu', action='store_true',
                    help='only the CPU of a floor round and of a system tick (every thread of '
                    'every process), alternating, and how many cores each keeps busy')
    ap.add_argument('--auth-cost', action='store_true',
                    help='only the cost of the seals: sealed (the default) and unsealed '
                    '(--no-auth) system runs alternating, /clock 10 Hz')
    args = ap.parse_args()
    isolation.ensure_isolated(shared=False)
    print(f'machine: {machine()}; '
          f'Fast DDS (loopback UDP); control 100 Hz; system runs '
          f'{args.duration} s sim; {args.repeats} alternating repeats: median rates, median '
          f'(range) of the per-repeat shares')
    if args.auth_cost:
        return auth_cost(args)
    if args.scheduling_cost:
        return scheduling_cost(args)
    if args.stages:
        return stages(args)
    if args.cpu:
        return cpu_budget(args)
    print('| n | floor: raw wait-set ping-pong, SCHED_BATCH (rounds/s) | the same, SCHED_OTHER '
          '(rounds/s) | system, fast tick path (ticks/s) | share of floor (range) | fast, '
          '--scheduling batch (ticks/s) | share of floor (range) | system, typed tick path '
          '(ticks/s) | share of floor (range) | max agent RSS (MB) |')
    print('|---|---|---|---|---|---|---|---|---|---|')
    ticks = int(round(args.duration / load_scenario('nominal').control_period))  # per system run
    compared = []
    for n in args.sizes:
        base, base_other, fast, batch, typed, rss, other = [], [], [], [], [], [], []
        for i in range(args.repeats):
            started = time.monotonic()
            base_other.append(measured_floor(n, ticks))
            base.append(measured_floor(n, ticks, scheduling='batch'))
            for rates, path, scheduling in ((fast, 'fast', 'normal'), (batch, 'fast', 'batch'),
                                            (typed, 'typed', 'normal')):
                rtf, mem, _ = system(n, args.duration, extra=('--tick-path', path,
                                                              '--scheduling', scheduling))
                rates.append(100 * rtf)
                rss.append(mem)
            if args.compare_tree:
                other.append(100 * system(n, args.duration, tree=args.compare_tree)[0])
            # progress on stderr (the table is stdout's): a repeat at n = 60 takes minutes
            print(f'bench_lockstep: n = {n}, repeat {i + 1}/{args.repeats} in '
                  f'{time.monotonic() - started:.0f} s: floor {base[-1]:.0f} / '
                  f'{base_other[-1]:.0f} rounds/s, fast {fast[-1]:.0f}, batch {batch[-1]:.0f}, '
                  f'typed {typed[-1]:.0f} ticks/s', file=sys.stderr, flush=True)
        print(f'| {n} | {statistics.median(base):.0f} | {statistics.median(base_other):.0f} | '
              f'{share(fast, base)} | '
              f'{share(batch, base)} | {share(typed, base)} | {max(rss):.0f} |', flush=True)
        if other:
            compared.append((n, fast, other))
    if compared:
        print(f'\nthis checkout against {args.compare_tree} (fast tick path, same repeats):')
        print('| n | this (ticks/s) | other (ticks/s) | this / other, median of repeats '
              '(range) |')
        print('|---|---|---|---|')
        for n, mine, theirs in compared:
            ratios = [a / b for a, b in zip(mine, theirs, strict=True)]
            print(f'| {n} | {statistics.median(mine):.0f} | {statistics.median(theirs):.0f} | '
                  f'{statistics.median(ratios):.2f} ({min(ratios):.2f}-{max(ratios):.2f}) |')
    if args.full:
        n = max(args.sizes)
        rtf, mem, err = system(n, 150.0)
        print(f'n = {n}, the whole 150 s nominal mission: {100 * rtf:.0f} ticks/s, final '
              f'position error {err:.2f} m, max agent RSS {mem:.0f} MB')


if __name__ == '__main__':
    main()
