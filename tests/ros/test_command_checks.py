"""The sim's command checks (sim_node.command_checks): what is dropped and counted, and the first-
publisher lock."""

import math


def test_command_checks():
    from sim_node.command_checks import command_problem
    from swarmlift_ros.wire import Command

    def cmd(tick=7, agent_id=2, force=(0.0, 0.0, 40.0)):
        return Command(0, 0, 'world', tick, agent_id, force, (0.0, 0.0, 0.0), 1, bytes(32))

    assert command_problem(cmd(), 2, 500.0, 7) is None
    assert command_problem(cmd(agent_id=3), 2, 500.0, 7)[0] == 'wrong agent id'
    assert command_problem(cmd(force=(math.nan, 0, 0)), 2, 500.0, 7)[0] == 'not finite'
    assert command_problem(cmd(force=(0, math.inf, 0)), 2, 500.0, 7)[0] == 'not finite'
    assert command_problem(cmd(force=(0, 0, 600)), 2, 500.0, 7)[0] == 'too large'
    assert command_problem(cmd(tick=6), 2, 500.0, 7)[0] == 'stale tick'
    assert command_problem(cmd(tick=6), 2, 500.0, None) is None  # real time: any tick


def test_sender_lock():
    from sim_node.command_checks import SenderLock
    lock = SenderLock()
    graph = [b'agent']
    assert lock.accept(1, lambda: graph)
    assert lock.accept(2, lambda: graph)
    graph.append(b'intruder')
    assert not lock.accept(1, lambda: graph)       # the intruder's own sequence
    assert lock.accept(3, lambda: graph)            # the agent goes on
    assert not lock.accept(3, lambda: graph)        # a repeat is not the locked writer
    assert lock.accept(6, lambda: graph)            # a gap (messages a slow reader lost)
    assert not lock.accept(2000, lambda: graph)     # but not a jump into another sequence
    # the agent is lost; its dead endpoint lingers on the graph
    lock.release(lambda: graph)
    graph.append(b'restarted')
    assert lock.accept(1, lambda: graph)            # the only new writer takes the lock
    assert lock.gid == b'restarted'
    two = SenderLock()
    assert not two.accept(1, lambda: [b'a', b'b'])  # first publisher unknown
    # ... unless the command was sealed: an unsealed writer on the topic (an intruder that
    # came first) does not keep agent K's sealed commands out
    sealed = SenderLock()
    assert sealed.accept(1, lambda: [b'a', b'b'], sealed=True)
    assert sealed.accept(2, lambda: [b'a', b'b'], sealed=True)
    assert not sealed.accept(1, lambda: [b'a', b'b'], sealed=True)  # another sequence
    lag = SenderLock()
    assert lag.accept(5, lambda: [])                 # the graph lags the first message
    assert lag.gid is None and lag.accept(6, lambda: [b'w'])
    assert lag.gid == b'w' and not lag.accept(1, lambda: [b'w', b'x'])
    # a live agent declared lost (too slow) takes its topic back
    lag.release(lambda: [b'w'])
    assert lag.accept(7, lambda: [b'w']) and lag.accept(8, lambda: [b'w'])
