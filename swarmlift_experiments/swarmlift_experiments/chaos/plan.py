"""Draw the faults of one chaos run, and its ending, from its seed."""

from __future__ import annotations

import dataclasses
import random

SHORT_STOP = (0.05, 0.15)       # wall s: well under the loss timeout (0.5 s)


RECORDER_STOP = (2.0, 6.0)      # wall s a recorder is stopped: under the sim's recorder_wait


LONG_STOP = (1.5, 2.5)          # wall s: well over it


LAST_FAULT = 0.7                # of the mission: no fault later, its outcome must show


ENDING_AT = 0.8                 # of the mission: a Ctrl-C or SIGKILL ending is sent then (at


                                # 0.9 a lock-step run three times faster than real time often
                                # completed before the signal landed)
ENDINGS = ('complete', 'sigint', 'sigkill')


@dataclasses.dataclass
class Fault:
    """One fault of a chaos run, at a sim time."""

    at: float                   # sim s
    kind: str                   # kill_agent, stop_agent, kill_recorder, stop_recorder
    agent: int = 0
    restart_after: float = 0.0  # wall s; 0: not restarted
    stop_for: float = 0.0       # wall s


def plan(seed: int, n: int, duration: float) -> tuple[list[Fault], str]:
    """Return the faults of one run (in the first 60 % of the mission) and its ending."""
    rng = random.Random(seed)
    faults = []
    for _ in range(rng.randint(3, 6)):
        at = rng.uniform(0.1, 0.6) * duration
        kind = rng.choices(['kill_agent', 'stop_agent', 'kill_recorder'], [3, 3, 1])[0]
        f = Fault(at, kind)
        if kind == 'kill_agent':
            f.restart_after = rng.choice([0.0, rng.uniform(1.0, 3.0)])
        elif kind == 'stop_agent':
            f.stop_for = rng.uniform(*rng.choice([SHORT_STOP, LONG_STOP]))
        else:
            f.restart_after = rng.uniform(0.5, 1.5)
        f.agent = rng.randint(1, n)  # a wish: the nearest flying agent is taken
        faults.append(f)
    ending = rng.choice(ENDINGS)
    # a stalled recorder, from a stream of its own: every seed keeps the faults it had before
    more = random.Random(f'stop_recorder {seed}')
    if more.random() < 0.5:
        faults.append(Fault(more.uniform(0.1, 0.6) * duration, 'stop_recorder',
                            stop_for=more.uniform(*RECORDER_STOP)))
    return sorted(faults, key=lambda f: f.at), ending
