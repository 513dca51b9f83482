"""Recorder pacing (sim_node.backpressure): the sim waits on a recorder for a bounded time only."""


def test_a_recorder_that_reports_but_does_not_move_holds_the_sim_for_a_bounded_time():
    """Back-pressure (sim_node.backpressure): the sim waits on a recorder more than the lead
    behind; one silent for the timeout, or whose bag stands still for the stall while the sim
    waits on it, is no longer waited for; time the sim did not run (a jump between two looks)
    is not waiting; a recorder that moves is waited for again and again."""
    from sim_node.backpressure import STALL_STEP, RecorderPacing
    said = []
    p = RecorderPacing(0.5, 1.0, said.append, said.append, stall=2.0)
    p.heard({'r': 1.0}, 0.0)
    assert not p.behind(1.4, 0.0) and p.behind(1.6, 0.0)
    for i in range(1, 15):   # it reports (0.1 s apart) but its bag stays at 1.0: 1.4 s
        p.heard({'r': 1.0}, 0.1 * i)
        assert p.behind(1.6, 0.1 * i), i
    p.heard({'r': 1.0}, 15.0)       # the sim did not run for 13.6 s: one step of waiting
    assert p.behind(1.6, 15.0)
    for i in range(1, 4):            # 1.9 s of waiting
        p.heard({'r': 1.0}, 15.0 + 0.1 * i)
        assert p.behind(1.6, 15.0 + 0.1 * i), i
    p.heard({'r': 1.0}, 15.5)
    p.behind(1.6, 15.5)
    assert 'r' not in p.recorders and 'stood at t = 1.00 s for 2.0 s' in said[-1], said
    assert not p.behind(1.6, 15.6)
    q = RecorderPacing(0.5, 1.0, said.append, said.append, stall=2.0)
    t = 1.6
    for i in range(100):    # it moves, slowly: 10 s of waiting in all, never dropped
        now = 0.1 * i
        q.heard({'r': 1.0 + 0.001 * i}, now)
        assert q.behind(t, now) and 'r' in q.recorders, i
    assert 0 < STALL_STEP <= 0.2
