"""What a bag holds of the periodic topics (swarmlift_bags.coverage): holes, tails, successors.

The expected counts are the ticks left out on purpose: stamps are whole multiples of the
period, as the sim sends them.
"""

import json

from swarmlift_bags.coverage import Coverage, describe, missing, periodic_topics

NS = 10**7   # 10 ms, the paper's control period


def _coverage(topic_ticks: dict[str, list[int]], period_ticks: dict[str, int] | None = None):
    cov = Coverage(periodic_topics('name: x\n'))
    for topic, ticks in topic_ticks.items():
        for t in ticks:
            cov.add(topic, t * NS * (period_ticks or {}).get(topic, 1))
    return json.loads(cov.to_json())


def test_a_hole_is_found_with_its_span_and_count_and_repeats_are_no_holes():
    ticks = list(range(0, 500)) + list(range(566, 1001)) + [700, 700]   # resent states
    got = _coverage({'/payload/state': ticks, '/clock': range(0, 101)}, {'/clock': 10})
    assert got['/payload/state']['gaps'] == [[4.99, 5.66, 66]]
    assert got['/clock']['gaps'] == [] and got['/clock']['period'] == 0.1
    gaps = missing([got], end=10.0)
    assert [(g.topic, g.missing) for g in gaps] == [('/payload/state', 66)]
    assert '66 messages missing' in describe(gaps) and '4.99-5.66 s' in describe(gaps)


def test_the_tail_the_head_and_what_a_successor_holds_are_counted_together():
    """A recorder killed at 4 s and its successor from 6 s on: what neither holds is
    missing, from the first bag's last to the second's first, and the tail past 9 s."""
    first = _coverage({'/payload/state': range(0, 401)})
    second = _coverage({'/payload/state': range(600, 901)})
    gaps = missing([first, second], end=10.0)
    assert [(g.start, g.end, g.missing) for g in gaps] == [(4.0, 6.0, 199), (9.0, 10.0, 100)]
    assert missing([first, second], end=None) == gaps[:1]   # interrupted: no tail due
    late = missing([second], end=9.0)
    assert [(g.start, g.end, g.missing) for g in late] == [(0.0, 6.0, 600)]


def test_agent_states_count_only_where_no_link_drops_them():
    """A state the link drops is never sent: its absence is no hole."""
    assert periodic_topics('name: x\n')('/agent_3/state')
    assert not periodic_topics('links: {state_loss: 0.1}\n')('/agent_3/state')
    assert not periodic_topics(None)('/agent_3/state')   # no scenario: unknown links
    assert periodic_topics(None)('/payload/state') and not periodic_topics(None)('/agent_1/cmd')
    agents = _coverage({f'/agent_{k}/state': list(range(0, 100)) + list(range(150, 200))
                        for k in range(1, 8)})
    line = describe(missing([agents], end=None))
    assert '/agent_<k>/state (k = 1-7)' in line and '350 messages' in line
