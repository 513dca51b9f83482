"""The record a chaos run's faults call for: each agent's losses and recoveries, and the match.

The sim records each agent's losses and recoveries (events.jsonl); the faults a run injects call
for some of them, in order. ``match`` tells a record that the faults explain, with stalls (an
agent silent past the loss timeout with no fault of ours: lost, then recovered at once), from one
that misses or invents events.
"""

from __future__ import annotations

from swarmlift_ros.topics import SimEventKind

LOST, RECOVERED = SimEventKind.AGENT_LOST, SimEventKind.AGENT_RECOVERED


def match(got: list[int], expected: list[int]) -> tuple[bool, int, bool]:
    """Return whether ``got`` is ``expected`` with stalls between, how many, and if complete.

    (consistent, stalls, complete): whether ``got`` is ``expected`` with stalls (an extra
    LOST at once followed by RECOVERED) between its events, how many stalls (the fewest that
    explain it), and whether every expected event is there (consistent but not complete: the
    rest may still come, or a stall is under way).
    """
    best: tuple[bool, int, bool] = (False, 0, False)

    def walk(i: int, j: int, stalls: int) -> None:
        nonlocal best
        if i == len(got):
            found = (True, stalls, j == len(expected))
            if (found[2], -found[1]) > (best[2], -best[1]) or not best[0]:
                best = found
            return
        if j < len(expected) and got[i] == expected[j]:
            walk(i + 1, j + 1, stalls)
        if got[i:i + 2] == [LOST, RECOVERED]:
            walk(i + 2, j, stalls + 1)
        elif got[i:] == [LOST]:  # a stall under way at the end
            found = (True, stalls, False)
            if not best[0]:
                best = found

    walk(0, 0, 0)
    return best
