"""Tally what an agent's state link delivered: which ticks came, and how old each state was."""

from __future__ import annotations


class Receipt:
    """The states an agent took, as it saw them: the ticks that came and each one's age.

    The age is the tick a state went out at less the tick of its stamp (when it was measured),
    in control periods: what the agent's link delay is, whether the sim's emulation or the
    network made it. A tick between the first and the last taken that never came is missed.
    """

    def __init__(self, period: float) -> None:
        self.period = period
        self.first = self.last = -1
        self.taken = 0
        self.ages: dict[int, int] = {}   # age in ticks -> states of that age

    def took(self, tick: int, stamp: float) -> None:
        """Count the state of ``tick`` stamped at sim time ``stamp``."""
        if self.first < 0:
            self.first = tick
        self.last = max(self.last, tick)
        self.taken += 1
        age = tick - round(stamp / self.period)
        self.ages[age] = self.ages.get(age, 0) + 1

    @property
    def missed(self) -> int:
        """Return how many ticks between the first and the last taken never came."""
        return 0 if self.first < 0 else self.last - self.first + 1 - self.taken

    def line(self) -> str:
        """Return the tally as the agent logs it on its way out (tests read it there)."""
        ages = ', '.join(f'{age}: {n}' for age, n in sorted(self.ages.items()))
        return (f'link: {self.taken} states taken of ticks {self.first}-{self.last}, '
                f'{self.missed} missed; ages in ticks {{{ages}}}')
