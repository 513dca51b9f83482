"""What a bag holds of the topics the sim sends at a fixed rate, and what it misses.

The sim stamps /clock, /payload/state and (unless a link drops states on purpose) every
``/agent_<k>/state`` with sim times that are whole multiples of the topic's period, from tick 0
on, lost agents or not. A bag of a lock-step run holds each of them at every period between
the first and the last it has; a step of more than one period between two stamps is a hole,
and a bag whose last stamp comes before the mission's end misses its tail. Both are measured
from the stamps the bag holds, not from anybody's word.

``Coverage`` follows the stamps as a bag is written (swarmlift_bags.bag.BagWriter), and what it
found goes into the bag's own metadata (custom_data ``swarmlift.coverage``); ``missing``
merges what the bags of one run cover and returns what none of them holds. Pure (no rclpy).
"""

from __future__ import annotations

import json
import re
from array import array
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import yaml

COVERAGE_KEY = 'swarmlift.coverage'

_AGENT_STATE = re.compile(r'^/agent_\d+/state$')

# a step of more than this many periods between two stamps is a hole (stamps are whole
# multiples of the period, up to the ns their float sim times round to)
HOLE = 1.5


def periodic_topics(scenario_yaml: str | None) -> Callable[[str], bool]:
    """Return which topics the sim sends at a fixed period, for the scenario given.

    /clock and /payload/state always; the agents' states only when the scenario is known and
    its links drop no state (a dropped state is never sent, so its absence is no hole).
    """
    agents = False
    if scenario_yaml:
        try:
            links = (yaml.safe_load(scenario_yaml) or {}).get('links') or {}
            agents = not float(links.get('state_loss', 0.0) or 0.0) > 0
        except (yaml.YAMLError, AttributeError, TypeError, ValueError):
            agents = False

    def periodic(topic: str) -> bool:
        return topic in ('/clock', '/payload/state') or (
            agents and _AGENT_STATE.match(topic) is not None)

    return periodic


@dataclass(frozen=True)
class Gap:
    """Messages of one topic that a bag (or every bag of a run) does not hold."""

    topic: str
    start: float    # sim s of the last message held before them (or where they begin)
    end: float      # sim s of the first message held after them (or the mission's end)
    missing: int    # messages

    def text(self) -> str:
        """Return the gap in words: topic, time span, count."""
        return f'{self.topic} {self.start:.2f}-{self.end:.2f} s ({self.missing} messages)'


class Coverage:
    """Follow the stamps of periodic topics as they are written; say what is there."""

    def __init__(self, periodic: Callable[[str], bool] | None) -> None:
        self.periodic = periodic
        self._stamps: dict[str, array] = {}
        self._seen: dict[str, bool] = {}   # topic: periodic or not, decided once

    def add(self, topic: str, stamp_ns: int) -> None:
        """Take one message's stamp (ns of sim time), if its topic is periodic."""
        if self.periodic is None:
            return
        keep = self._seen.get(topic)
        if keep is None:
            keep = self._seen[topic] = self.periodic(topic)
        if keep:
            self._stamps.setdefault(topic, array('q')).append(stamp_ns)

    def summary(self) -> dict:
        """Return {topic: {first, last, period, count, gaps}} in sim s, as JSON can hold it."""
        out = {}
        for topic, stamps in self._stamps.items():
            out[topic] = _one_topic(np.unique(np.frombuffer(stamps, dtype=np.int64)))
        return out

    def to_json(self) -> str:
        """Return the summary as the JSON text the bag's metadata stores."""
        return json.dumps(self.summary(), sort_keys=True, allow_nan=False)


def _one_topic(stamps: np.ndarray) -> dict:
    """Return first, last, period, count and the holes of one topic's sorted unique stamps."""
    steps = np.diff(stamps)
    period = int(steps.min()) if steps.size else 0
    holes = []
    if period > 0:
        for i in np.flatnonzero(steps > HOLE * period):
            a, b = int(stamps[i]), int(stamps[i + 1])
            holes.append([a * 1e-9, b * 1e-9, round((b - a) / period) - 1])
    return {'first': int(stamps[0]) * 1e-9, 'last': int(stamps[-1]) * 1e-9,
            'period': period * 1e-9, 'count': int(stamps.size), 'gaps': holes}


def read_coverage(custom: dict) -> dict | None:
    """Return the coverage a bag's custom_data holds, or None (a bag written without it)."""
    text = custom.get(COVERAGE_KEY)
    if not text:
        return None
    try:
        data = json.loads(text)
    except ValueError:
        return None
    return data if isinstance(data, dict) else None


def missing(coverages: list[dict], end: float | None, start: float = 0.0) -> list[Gap]:
    """Return what of [start, end] sim s none of the bags holds, topic by topic.

    ``coverages`` are the bags' ``Coverage.summary()``; ``end`` is the mission's last sim time
    (None: unknown, then only the holes between what the bags hold count). A topic no bag
    holds at all is not counted here: the bags' topic lists say so.
    """
    gaps: list[Gap] = []
    topics = sorted({t for c in coverages for t in c})
    for topic in topics:
        parts = [c[topic] for c in coverages if topic in c and c[topic].get('count')]
        period = min((p['period'] for p in parts if p['period'] > 0), default=0.0)
        if period <= 0:
            continue
        # what each bag holds: [first, last] without its holes
        held = []
        for p in parts:
            at = p['first']
            for a, b, _ in p['gaps']:
                held.append((at, a))
                at = b
            held.append((at, p['last']))
        held.sort()
        at = start - period   # the first message due is at ``start``
        for a, b in held:
            if a - at > HOLE * period:
                gaps.append(Gap(topic, max(at, start), a, round((a - at) / period) - 1))
            at = max(at, b)
        tail = 0 if end is None else int(np.floor((end - at) / period + 1e-6))
        if tail > 0:   # due at at + period, ..., up to ``end``
            gaps.append(Gap(topic, max(at, start), end, tail))
    return [g for g in gaps if g.missing > 0]


def describe(gaps: list[Gap], limit: int = 6) -> str:
    """Return the gaps in one line: each time span, its topics and counts (``limit`` spans).

    Topics missing over the same span (a stalled recorder misses all of them) share a part;
    the agents' states are named together.
    """
    spans: dict[tuple[float, float], list[Gap]] = {}
    for g in gaps:
        spans.setdefault((round(g.start, 2), round(g.end, 2)), []).append(g)
    parts = []
    for (a, b), group in sorted(spans.items()):
        agents = sorted(int(g.topic.split('_')[1].split('/')[0]) for g in group
                        if _AGENT_STATE.match(g.topic))
        names = [g.topic for g in group if not _AGENT_STATE.match(g.topic)]
        if agents:
            names.append(f'/agent_<k>/state (k = {_ranges(agents)})')
        parts.append(f'{", ".join(names)} over t = {a:.2f}-{b:.2f} s '
                     f'({sum(g.missing for g in group)} messages)')
    total = sum(g.missing for g in gaps)
    more = f'; and {len(parts) - limit} more spans' if len(parts) > limit else ''
    return f'{total} messages missing from the bags: {"; ".join(parts[:limit])}{more}'


def _ranges(ks: list[int]) -> str:
    """Return 1, 2, 3, 5 as '1-3, 5'."""
    out, start = [], ks[0]
    for prev, k in zip(ks, [*ks[1:], None], strict=True):
        if k != prev + 1 if k is not None else True:
            out.append(str(start) if start == prev else f'{start}-{prev}')
            start = k
    return ', '.join(out)


def as_json(gaps: list[Gap]) -> list[dict]:
    """Return the gaps as the list status.json and the summary hold."""
    return [{'topic': g.topic, 'start': round(g.start, 6), 'end': round(g.end, 6),
             'missing': g.missing} for g in gaps]
