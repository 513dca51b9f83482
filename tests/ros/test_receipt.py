"""The agent's tally of what its state link delivered (agent_node.receipt)."""

from agent_node.receipt import Receipt


def test_the_tally_counts_ages_in_ticks_and_the_ticks_that_never_came():
    r = Receipt(0.01)
    assert r.missed == 0 and 'link: 0 states taken' in r.line()
    for tick in (5, 6, 8, 9, 12):   # 7, 10 and 11 never came
        r.took(tick, (tick - 3) * 0.01 + 1e-12)   # stamped three ticks before it went out
    r.took(13, 0.13)                              # one that came at once
    assert (r.first, r.last, r.taken, r.missed) == (5, 13, 6, 3)
    assert r.ages == {3: 5, 0: 1}
    assert r.line() == 'link: 6 states taken of ticks 5-13, 3 missed; ages in ticks {0: 1, 3: 5}'
