"""The floor of the lock-step benchmark: the best round trip Python has on this machine.

A hub sends one state-sized AgentState as bytes to each of n echo processes and waits for all n
replies, every side waiting with swarmlift_ros.waitset and no executor; and what one seal, one
check and one empty wait cost in this process. Used by ``bench/bench_lockstep.py``.
"""

import sys
import time

from _mission import ROOT, proc_cpu

from swarmlift_sandbox.children import ChildProcesses

STALL = 5.0  # wall s: a floor round without every reply by then is stalled


class Stalled(RuntimeError):
    """A floor round did not get every reply within STALL (the measurement is void)."""


def floor(n, rounds=2000, scheduling='normal', cpu=None):
    """Return the rounds per second of hub -> n echo processes -> hub.

    The machine's best Python round trip (the raw wait-set ping-pong): serialized bytes of a
    sealed 2-neighbour AgentState out, a command's bytes back, both sides waiting with
    swarmlift_ros.waitset (no executor), every process (the hub's threads: for this round
    trip) under ``scheduling`` (swarmlift_ros.process.set_scheduling). Raises Stalled when a
    round gets no reply from some echo within STALL. With a dict ``cpu``, it gets the CPU
    seconds of the measured rounds ('cpu': this process's, all threads, and the echoes') and
    their wall seconds ('wall').
    """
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
        _wait_for_echoes(node, pubs)
        template = AgentState()
        template.neighbours = [NeighbourState(), NeighbourState()]
        state = serialize_message(template)
        echoes = [child.pid for child in procs.children.values()]
        try:
            wall, used = _ping_pong(pubs, wait, got, state, rounds, echoes)
        finally:
            wait.destroy()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            set_scheduling('normal')
    if cpu is not None:
        cpu.update(cpu=used, wall=wall)
    return rounds / wall


def _ping_pong(pubs, wait, got, state, rounds, echoes) -> tuple[float, float]:
    """Return the wall s and the CPU s (the hub's and the echoes') of ``rounds`` rounds.

    Fifty rounds of warm-up come first, unmeasured.
    """
    n = len(pubs)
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
    return time.perf_counter() - t0, time.process_time() + proc_cpu(echoes) - cpu0


def _wait_for_echoes(node, pubs) -> None:
    """Return once every echo's reader and writer is in the hub's graph, and a second more."""
    n = len(pubs)
    deadline = time.monotonic() + 60
    while any(p.get_subscription_count() == 0 for p in pubs) or any(
            node.count_publishers(f'/agent_{k}/cmd') == 0 for k in range(1, n + 1)):
        time.sleep(0.05)
        if time.monotonic() > deadline:
            raise RuntimeError('echo processes did not appear')
    time.sleep(1.0)   # the graph shows an endpoint a little before every peer matched it


def measured_floor(n, rounds, tries=3, scheduling='normal', cpu=None):
    """floor(n, rounds, scheduling, cpu), measured again (and said on stderr) when a round
    stalls."""
    for _ in range(tries - 1):
        try:
            return floor(n, rounds, scheduling, cpu)
        except Stalled as exc:
            print(f'{exc}: measured again', file=sys.stderr, flush=True)
    return floor(n, rounds, scheduling, cpu)


def seal_costs(rounds=20000):
    """(us per seal, us per check, us per HMAC-SHA256 of the same bytes) in this process, of a
    2-neighbour AgentState's bytes as the fast tick path sends them (swarmlift_ros.wire), hot:
    a lower bound of the cost in flight, where the code runs cold between two ticks. The HMAC
    (stdlib, a 32-byte key) is what keyed BLAKE2b replaced (docs/security.md)."""
    import hmac
    import timeit

    from swarmlift_ros import wire
    from swarmlift_sandbox import auth
    data = wire.encode_state(5, 0, 'world', 5, 3, 0, (0.0, 0.0, 10.0), (0.0, 0.0, 0.0),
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
