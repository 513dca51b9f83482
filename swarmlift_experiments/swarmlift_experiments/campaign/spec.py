"""Read and check a campaign spec, and draw its cases: what varies, and what counts as success."""

from __future__ import annotations

import copy
import dataclasses
import itertools
import json
import math
import os
import pathlib
from dataclasses import dataclass

import numpy as np

from swarmlift.files import InvalidContent
from swarmlift.scenario import ScenarioError, read_raw, set_key
from swarmlift.scenario_checks import validate
from swarmlift_ros.scenarios import read_scenario_raw, resolve
from swarmlift_ros.share import share_path

SPEC_KEYS = {'name', 'description', 'base', 'seed', 'cases', 'duration', 'vary', 'success',
             'success_for'}

# top-level keys a campaign may vary besides section.field ones: the base scenario (a name or
# file, as ``base``), the law (swarmlift.laws) and its settings (a whole mapping, drawn as its
# JSON text so that a report can group by it), so that one spec flies every case, law and
# ablation on the same draws
WHOLE_KEYS = ('base', 'law', 'law_params')


DIST_KINDS = {'uniform', 'int', 'choice', 'grid'}


FAILURE_KEYS = {'count', 'at', 'restart_after', 'restart_probability', 'agents'}


OBSTACLE_KEYS = {'count', 'low', 'high'}


GENERATORS = {'failures': (FAILURE_KEYS, {'count', 'at'}),   # allowed, required
              'obstacles': (OBSTACLE_KEYS, OBSTACLE_KEYS)}


CRITERIA = {'final_position_error': 'm at most', 'final_tilt_error_deg': 'deg at most',
            'never_flipped': 'true or false', 'min_clearance': 'm at least',
            'settle_time': 's at most'}


class SpecError(InvalidContent):
    """A campaign spec is invalid. ``errors`` lists every problem found."""


def _is_dist(v) -> bool:
    return isinstance(v, dict) and len(v) == 1 and next(iter(v)) in DIST_KINDS


def _check_dist(where: str, v, errors: list[str]) -> None:
    """Check a fixed value (anything but a mapping) or one distribution; add what is wrong."""
    if not isinstance(v, dict):
        return
    if not _is_dist(v):
        errors.append(f'{where}: a distribution is one of {sorted(DIST_KINDS)}, got {v!r}')
        return
    kind, arg = next(iter(v.items()))
    if not isinstance(arg, list) or not arg:
        errors.append(f'{where}.{kind}: must be a non-empty list, got {arg!r}')
    elif kind in ('uniform', 'int'):
        if len(arg) != 2:
            errors.append(f'{where}.{kind}: must be [lo, hi], got {arg!r}')
            return
        lo, hi = (np.asarray(a, dtype=float) if _numeric(a) else None for a in arg)
        if lo is None or hi is None or lo.shape != hi.shape:
            errors.append(f'{where}.{kind}: lo and hi must be numbers or vectors of one '
                          f'length, got {arg!r}')
        elif np.any(hi < lo):
            errors.append(f'{where}.{kind}: hi must be >= lo, got {arg!r}')
        elif kind == 'int' and (lo.shape or any(float(a) != int(a) for a in arg)):
            errors.append(f'{where}.int: bounds must be integers, got {arg!r}')


def _numeric(a) -> bool:
    try:
        x = np.asarray(a, dtype=float)
    except (TypeError, ValueError):
        return False
    return x.ndim <= 1 and bool(np.all(np.isfinite(x)))


@dataclass
class Spec:
    """A checked campaign spec."""

    name: str
    base: pathlib.Path
    seed: int
    cases: int
    duration: float | None
    vary: dict
    success: dict
    raw: dict
    base_raw: dict
    success_for: dict = dataclasses.field(default_factory=dict)   # base name: overrides
    bases: dict = dataclasses.field(default_factory=dict)         # base name: its raw scenario

    def success_of(self, drawn: dict) -> dict:
        """Return the success criteria of a case: the spec's, and its base's overrides."""
        base = drawn.get('base', self.raw.get('base'))
        return {**self.success, **(self.success_for.get(str(base)) or {})}

    @property
    def grids(self) -> list[tuple[str, list]]:
        """(path, values) of every grid, in the spec's order."""
        return grids_of(self.vary)


def grids_of(vary: dict) -> list[tuple[str, list]]:
    """Return (dotted key, values) of every grid of a spec's ``vary``, in its order."""
    return [(key, v['grid']) for key, v in _leaves(vary) if _is_dist(v) and 'grid' in v]


def _leaves(vary: dict, prefix: str = ''):
    """(dotted key, value) of every varied value, generator mappings walked one level."""
    for key, v in vary.items():
        path = f'{prefix}{key}'
        if not prefix and key in ('failures', 'obstacles') and isinstance(v, dict):
            yield from ((f'{key}.{k}', x) for k, x in v.items())  # a generator's settings
        elif isinstance(v, dict) and not _is_dist(v):
            yield from _leaves(v, path + '.')
        else:
            yield path, v


def load_spec(path: str | os.PathLike) -> Spec:
    """Read and check a spec; SpecError names every problem (and the base scenario's)."""
    src = str(path)
    try:   # extends: a spec beside it, or a shipped one by name
        raw = read_raw(path, bases=(share_path('swarmlift_experiments', 'campaigns'),),
                       what='campaign spec')
    except ScenarioError as exc:
        raise SpecError(src, exc.errors) from None
    errors = [f'{k}: unknown key (allowed: {sorted(SPEC_KEYS)})' for k in raw
              if k not in SPEC_KEYS]
    base_raw, base = {}, None
    if 'base' not in raw:
        errors.append('base: missing (a scenario file or shipped name)')
    else:
        try:
            base = resolve(raw['base'])
            base_raw = read_scenario_raw(base)
        except ScenarioError as exc:
            errors.append(f'base: {exc}')
    seed, cases = raw.get('seed', 0), raw.get('cases', 100)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        errors.append(f'seed: must be an integer >= 0, got {seed!r}')
    if not isinstance(cases, int) or isinstance(cases, bool) or cases < 1:
        errors.append(f'cases: must be an integer >= 1, got {cases!r}')
    duration = raw.get('duration')
    if duration is not None and (not isinstance(duration, (int, float)) or
                                 isinstance(duration, bool) or not 0 < duration < 1e5):
        errors.append(f'duration: must be a number of sim s in (0, 1e5), got {duration!r}')
    vary = _check_vary(raw.get('vary') or {}, errors)
    success = _check_success(raw.get('success') or {}, errors)
    success_for = raw.get('success_for') or {}
    if not isinstance(success_for, dict):
        errors.append(f'success_for: must map a base scenario to criteria, got {success_for!r}')
        success_for = {}
    for name, crit in success_for.items():
        sub: list[str] = []
        _check_success(crit, sub)
        errors += [f'success_for.{name}: {e}' for e in sub]
    bases = {}
    for name in _choices(vary.get('base')):
        try:
            bases[str(name)] = read_scenario_raw(resolve(str(name)))
        except ScenarioError as exc:
            errors.append(f'vary.base: {exc}')
    for name in _choices(vary.get('law')):
        from swarmlift import laws
        try:
            laws.resolve(str(name))
        except laws.LawError as exc:
            errors.append(f'vary.law: {exc}')
    spec = Spec(str(raw.get('name', pathlib.Path(src).stem)), base, seed, cases,
                None if duration is None else float(duration), vary, success, raw, base_raw,
                success_for, bases)
    if not errors:  # draw a few cases: a distribution the scenario refuses is named now
        for i in sorted({0, spec.cases - 1, *range(min(spec.cases, 20))}):
            try:
                case_scenario(spec, i)
            except ScenarioError as exc:
                errors += [f'case {i}: {e}' for e in exc.errors]
                break
    if errors:
        raise SpecError(src, errors)
    return spec


def _check_vary(vary, errors: list[str]) -> dict:
    """Return the spec's ``vary`` mapping, adding what is wrong with it to ``errors``."""
    if not isinstance(vary, dict):
        errors.append(f'vary: must be a mapping, got {vary!r}')
        vary = {}
    for key, v in vary.items():
        if key in GENERATORS:
            allowed, required = GENERATORS[key]
            if not isinstance(v, dict):
                errors.append(f'vary.{key}: must be a mapping of {sorted(allowed)}')
                continue
            errors += [f'vary.{key}.{k}: unknown key (allowed: {sorted(allowed)})'
                       for k in v if k not in allowed]
            errors += [f'vary.{key}.{k}: missing' for k in sorted(required) if k not in v]
        elif '.' not in key and key not in WHOLE_KEYS:
            errors.append(f'vary.{key}: a scenario key (section.field, e.g. '
                          f'mission.azimuth_deg), {", ".join(WHOLE_KEYS)}, failures or '
                          'obstacles')
    for key, v in _leaves(vary):
        _check_dist(f'vary.{key}', v, errors)
    return vary


def _check_success(success, errors: list[str]) -> dict:
    """Return the spec's ``success`` criteria, adding what is wrong with them to ``errors``."""
    if not isinstance(success, dict) or not success:
        errors.append(f'success: must name at least one of {sorted(CRITERIA)}')
        success = {}
    for k, v in success.items():
        if k not in CRITERIA:
            errors.append(f'success.{k}: unknown criterion (allowed: {sorted(CRITERIA)})')
        elif k == 'never_flipped':
            if not isinstance(v, bool):
                errors.append(f'success.never_flipped: must be true or false, got {v!r}')
        elif not isinstance(v, (int, float)) or isinstance(v, bool) or not math.isfinite(v):
            errors.append(f'success.{k}: must be a number ({CRITERIA[k]}), got {v!r}')
    return success


def _choices(v) -> list:
    """Return every value a fixed value, a choice or a grid can take (others: none)."""
    if v is None:
        return []
    if not _is_dist(v):
        return [v]
    kind, arg = next(iter(v.items()))
    return list(arg) if kind in ('choice', 'grid') and isinstance(arg, list) else []


def _draw(v, rng: np.random.Generator, grid_value):
    if not _is_dist(v):
        return v
    kind, arg = next(iter(v.items()))
    if kind == 'grid':
        return grid_value
    if kind == 'choice':
        return arg[int(rng.integers(len(arg)))]
    if kind == 'int':
        return int(rng.integers(int(arg[0]), int(arg[1]) + 1))
    lo, hi = (np.asarray(a, dtype=float) for a in arg)
    x = np.asarray(rng.uniform(lo, hi))
    return x.tolist() if x.ndim else float(x)


# grids whose cells fly the same draws: what compares models (laws, engines) on the same case
SHARED = ('law', 'law_params', 'physics.engine', 'physics.mujoco_cable')


def _drawn_as(spec: Spec, index: int) -> int:
    """Return the index whose draws case ``index`` flies: its own, or its shared cells' first."""
    grids = dict(spec.grids)
    return index // math.prod(len(grids[k]) for k in SHARED if k in grids)


def draws(spec: Spec, index: int) -> dict:
    """Return the drawn value of every varied key for case ``index`` (dotted keys)."""
    # the shared grids (laws, their settings, engines) turn fastest, and their cases share
    # every other draw: with two laws, index 2j and 2j + 1 fly the same case with each
    grids = [g for g in spec.grids if g[0] not in SHARED] + \
        [g for g in spec.grids if g[0] in SHARED]
    rng = np.random.default_rng([spec.seed, _drawn_as(spec, index)])
    combos = list(itertools.product(*[values for _, values in grids])) if grids else [()]
    grid_at = dict(zip([k for k, _ in grids], combos[index % len(combos)], strict=True))
    out = {key: _draw(v, rng, grid_at.get(key)) for key, v in _leaves(spec.vary)}
    if 'law_params' in out:
        out['law_params'] = json.dumps(out['law_params'] or {}, sort_keys=True)
    return out


def case_scenario(spec: Spec, index: int) -> tuple[dict, dict]:
    """(drawn values, the case's raw scenario); ScenarioError if the scenario refuses it."""
    d = draws(spec, index)
    data = copy.deepcopy(spec.bases[str(d['base'])] if 'base' in d else spec.base_raw)
    data['name'] = f'{spec.name}-{index}'
    rng = np.random.default_rng([spec.seed, _drawn_as(spec, index), 1])  # the generators'
    n = int(d.get('physics.n', (data.get('physics') or {}).get('n', 7)))
    for key, value in d.items():
        head = key.split('.')[0]
        if head in ('failures', 'obstacles', 'base'):
            continue
        if key == 'law':
            data['law'] = str(value)
            continue
        if key == 'law_params':
            data['law_params'] = json.loads(value)
            continue
        set_key(data, key, value)
    if 'vary' in spec.raw and 'failures' in spec.vary:
        count = int(d['failures.count'])
        if not 0 <= count <= n:
            raise ScenarioError(data['name'], [f'failures.count: {count} of {n} agents'])
        agents = d.get('failures.agents')
        pool = list(range(1, n + 1)) if agents is None else list(agents)
        chosen = sorted(int(a) for a in rng.choice(pool, size=count, replace=False))
        fails = []
        for j, agent in enumerate(chosen):
            at = float(_draw(spec.vary['failures']['at'], rng, None)) if j else \
                float(d['failures.at'])
            f = {'agent': agent, 'at': at}
            prob = float(d.get('failures.restart_probability', 0.0) or 0.0)
            if 'failures.restart_after' in d and rng.uniform() < prob:
                f['restart_at'] = at + float(_draw(spec.vary['failures']['restart_after'], rng,
                                                   None))
            fails.append(f)
        data['failures'] = fails
        d['failures.agents_failed'] = chosen
        d['failures.times'] = [f['at'] for f in fails]
        d['failures.first_at'] = min(d['failures.times'], default=math.nan)
        d.pop('failures.at')  # the first agent's draw; times and first_at say it all
        d['failures.restarted'] = sum('restart_at' in f for f in fails)
        # how close the failed agents sit on the anchor ring (agent k hangs from anchor k,
        # the anchors equally spaced): 1 for neighbours; None for fewer than two
        d['failures.min_ring_gap'] = min(
            (min(abs(a - b), n - abs(a - b)) for a, b in itertools.combinations(chosen, 2)),
            default=None)
    if 'vary' in spec.raw and 'obstacles' in spec.vary:
        count = int(d['obstacles.count'])
        lo = np.asarray(d['obstacles.low'], dtype=float)
        hi = np.asarray(d['obstacles.high'], dtype=float)
        pts = rng.uniform(lo, hi, size=(count, 3))
        data.setdefault('world', {})
        data['world'] = dict(data['world'] or {}, obstacles=pts.tolist())
    if spec.duration is not None:
        data.setdefault('mission', {})['duration'] = spec.duration
    errors = validate(data, data['name'])
    if errors:
        raise ScenarioError(data['name'], errors)
    return d, data
