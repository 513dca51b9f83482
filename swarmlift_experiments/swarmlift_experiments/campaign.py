"""campaign: many randomized missions of the in-process runner, spread on Dask.

    scripts/campaign SPEC.yaml [--out DIR] [--workers N | --scheduler ADDRESS] [--cases K]
                     [--resume] [--verify-distributed K]

A spec (a file, or one shipped in swarmlift_experiments/campaigns/) names a base scenario,
what varies and what counts as success::

    name: agent_failures
    base: nominal                 # a scenario file or shipped name
    seed: 1
    cases: 500
    duration: 90                  # sim s of every case (default: the scenario's)
    vary:                         # scenario keys (dotted) or the generators failures/obstacles
      mission.azimuth_deg: {uniform: [-90, 0]}
      physics.n: {choice: [5, 7, 9]}
      world.wind: {amplitude: {uniform: [0, 60]}, frequency: {grid: [0.1, 0.3, 1.0]},
                   direction: [1, -1, 0], start: 30, end: 40}
      failures: {count: {int: [1, 4]}, at: {uniform: [5, 60]}, restart_after: {uniform: [5, 20]},
                 restart_probability: 0.5}
      obstacles: {count: {int: [0, 3]}, low: [3, 3, 4], high: [12, 12, 10]}
    success:                      # every one must hold
      final_position_error: 1.0   # m at most
      final_tilt_error_deg: 5.0   # deg at most
      never_flipped: true         # the payload's body z stays above the horizon
      min_clearance: 0.5          # m at least, obstacle to payload, agents and cables
      settle_time: 120            # s at most, position and attitude

A value is fixed, or a distribution: ``{uniform: [lo, hi]}`` (lo and hi may be vectors),
``{int: [lo, hi]}`` (inclusive), ``{choice: [a, b, ...]}``, ``{grid: [a, b, ...]}``. The grids
are crossed and walked in order (case i takes combination i mod their product); everything
else is drawn from ``numpy.random.default_rng([seed, i])``, so a case is the same whatever the
worker count, the order of completion or a resume.

Each case is one row of ``DIR/results.parquet``: its index, the drawn values (``p.<key>``),
the full run summary (``s.<field>``), the verdicts (``ok.<criterion>``, ``success``) and, if it
raised, the error (a row too: a blow-up is a failed case, never a dead campaign). The spec and
the software version are written beside it (``spec.yaml``, ``version.json``), the report by
``scripts/campaign-report DIR`` (swarmlift_experiments.campaign_report). Finished rows are kept in
``DIR/rows.jsonl`` as they come: Ctrl-C keeps them and ``--resume`` skips them. A worker that
dies costs its case one retry on another worker (Dask's ``allowed-failures`` is 1); a second
death is a row with the error.

The Dask cluster runs inside the campaign's loopback-only network namespace
(swarmlift_sandbox.isolation), like everything else here: ``--scheduler`` reaches schedulers
started in it (see tests/test_campaign.py), or, with SWARMLIFT_NETWORK=1, a real cluster.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import itertools
import json
import math
import os
import pathlib
import shutil
import signal
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass

import numpy as np
import yaml

from swarmlift.exitcodes import ExitCode
from swarmlift.files import (
    WRITE_FAILED,
    InputError,
    InvalidContent,
    disk_fault,
    fault_message,
    read_yaml,
    write_atomic,
)
from swarmlift.scenario import ScenarioError, build, validate
from swarmlift_ros.share import share_path

SPEC_KEYS = {'name', 'description', 'base', 'seed', 'cases', 'duration', 'vary', 'success'}
DIST_KINDS = {'uniform', 'int', 'choice', 'grid'}
FAILURE_KEYS = {'count', 'at', 'restart_after', 'restart_probability', 'agents'}
OBSTACLE_KEYS = {'count', 'low', 'high'}
GENERATORS = {'failures': (FAILURE_KEYS, {'count', 'at'}),   # allowed, required
              'obstacles': (OBSTACLE_KEYS, OBSTACLE_KEYS)}
CRITERIA = {'final_position_error': 'm at most', 'final_tilt_error_deg': 'deg at most',
            'never_flipped': 'true or false', 'min_clearance': 'm at least',
            'settle_time': 's at most'}
ALLOWED_FAILURES = 1   # a case whose worker dies is run once more, elsewhere
DIE_ON = 'SWARMLIFT_CAMPAIGN_DIE_ON'  # fault injection: case indexes whose worker dies


class SpecError(InvalidContent):
    """A campaign spec is invalid. ``errors`` lists every problem found."""


# --- the spec --------------------------------------------------------------------------------

def _is_dist(v) -> bool:
    return isinstance(v, dict) and len(v) == 1 and next(iter(v)) in DIST_KINDS


def _check_dist(where: str, v, errors: list[str]) -> None:
    """A fixed value (anything but a mapping) or one distribution."""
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
    name: str
    base: pathlib.Path
    seed: int
    cases: int
    duration: float | None
    vary: dict
    success: dict
    raw: dict
    base_raw: dict

    @property
    def grids(self) -> list[tuple[str, list]]:
        """(path, values) of every grid, in the spec's order."""
        out = []
        for key, v in _leaves(self.vary):
            if _is_dist(v) and 'grid' in v:
                out.append((key, v['grid']))
        return out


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
    from swarmlift_ros.scenarios import read_raw, resolve
    src = str(path)
    try:
        raw = read_yaml(path, 'campaign spec')
    except InputError as exc:
        raise SpecError(src, [exc.reason]) from None
    if not isinstance(raw, dict):
        raise SpecError(src, ['must be a mapping'])
    errors = [f'{k}: unknown key (allowed: {sorted(SPEC_KEYS)})' for k in raw
              if k not in SPEC_KEYS]
    base_raw, base = {}, None
    if 'base' not in raw:
        errors.append('base: missing (a scenario file or shipped name)')
    else:
        try:
            base = resolve(raw['base'])
            base_raw = read_raw(base)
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
    vary = raw.get('vary') or {}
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
        elif '.' not in key:
            errors.append(f'vary.{key}: a scenario key (section.field, e.g. '
                          f'mission.azimuth_deg), failures or obstacles')
    for key, v in _leaves(vary):
        _check_dist(f'vary.{key}', v, errors)
    success = raw.get('success') or {}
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
    spec = Spec(str(raw.get('name', pathlib.Path(src).stem)), base, seed, cases,
                None if duration is None else float(duration), vary, success, raw, base_raw)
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


# --- drawing a case ----------------------------------------------------------------------------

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


def draws(spec: Spec, index: int) -> dict:
    """The drawn value of every varied key for case ``index`` (dotted keys)."""
    rng = np.random.default_rng([spec.seed, index])
    grids = spec.grids
    combos = list(itertools.product(*[values for _, values in grids])) if grids else [()]
    grid_at = dict(zip([k for k, _ in grids], combos[index % len(combos)], strict=True))
    return {key: _draw(v, rng, grid_at.get(key)) for key, v in _leaves(spec.vary)}


def case_scenario(spec: Spec, index: int) -> tuple[dict, dict]:
    """(drawn values, the case's raw scenario); ScenarioError if the scenario refuses it."""
    d = draws(spec, index)
    data = copy.deepcopy(spec.base_raw)
    data['name'] = f'{spec.name}-{index}'
    rng = np.random.default_rng([spec.seed, index, 1])  # the generators' own choices
    n = int(d.get('physics.n', (data.get('physics') or {}).get('n', 7)))
    for key, value in d.items():
        head = key.split('.')[0]
        if head in ('failures', 'obstacles'):
            continue
        *parents, leaf = key.split('.')
        node = data
        for part in parents:  # a missing or empty (None) section becomes a mapping
            if not isinstance(node.get(part), dict):
                node[part] = {}
            node = node[part]
        node[leaf] = value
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


# --- running a case (on a worker) --------------------------------------------------------------

OBSTACLE_DISTANCES = ('min_obstacle_to_payload', 'min_obstacle_to_agents',
                      'min_obstacle_to_cables')


def clearance(get) -> float:
    """The smallest obstacle distance of a run (payload, agents, cables; ``get(field)`` of the
    summary), NaN when the run had no obstacle."""
    vals = [v for v in (get(f) for f in OBSTACLE_DISTANCES)
            if v is not None and not math.isnan(v)]
    return min(vals) if vals else math.nan


def verdicts(success: dict, s: dict, min_bz: float) -> dict:
    ok = {}
    for k, v in success.items():
        if k == 'never_flipped':
            ok[k] = (min_bz > 0.0) if v else True
        elif k == 'min_clearance':
            c = clearance(s.get)
            ok[k] = math.isnan(c) or c >= v
        elif k == 'settle_time':
            ok[k] = all(not math.isnan(s[f]) and s[f] <= v
                        for f in ('settle_time_position', 'settle_time_attitude'))
        else:
            ok[k] = not math.isnan(s[k]) and s[k] <= v
    return ok


def run_case(spec: Spec, index: int) -> dict:
    """One case, as a row; never raises (an exception is the row's error)."""
    from swarmlift import inprocess
    if str(index) in os.environ.get(DIE_ON, '').split(','):
        os._exit(70)  # fault injection (tests): the worker process dies in this case
    row = {'index': index, 'error': None, 'worker_pid': os.getpid()}
    wall0 = time.perf_counter()
    try:
        d, data = case_scenario(spec, index)
        row.update({f'p.{k}': v for k, v in d.items()})
        sc = build(data, f'{spec.name}-{index}')
        res = inprocess.run(sc)
        s = res.summary.as_dict()
        row.update({f's.{k}': v for k, v in s.items()})
        # the payload's body z axis (third column of R) against the world's up
        min_bz = float(np.min(res.traj['R'][:, 2, 2]))
        row['s.min_body_z_up'] = min_bz
        ok = verdicts(spec.success, s, min_bz)
        row.update({f'ok.{k}': v for k, v in ok.items()})
        row['success'] = all(ok.values())
    except Exception as exc:  # noqa: BLE001 - a case that raises is a row with its error
        row['error'] = f'{type(exc).__name__}: {exc}'
        row['traceback'] = traceback.format_exc(limit=4)
        row['success'] = False
    row['wall_s'] = time.perf_counter() - wall0
    return row


# --- the campaign ------------------------------------------------------------------------------

class Journal:
    """Finished rows, one JSON line each, as they come (what Ctrl-C and a crash keep)."""

    def __init__(self, out: pathlib.Path) -> None:
        self.path = out / 'rows.jsonl'
        self.fault: str | None = None   # why the disk refused a row: the campaign stops

    def done(self) -> dict[int, dict]:
        rows = {}
        try:
            lines = self.path.read_text().splitlines()
        except OSError:
            return rows
        for line in lines:
            try:
                row = json.loads(line)
            except ValueError:  # a line cut short by a kill
                continue
            rows[int(row['index'])] = row
        return rows

    def add(self, f, row: dict) -> bool:
        """Append ``row`` to the unbuffered journal ``f``; False (and ``fault``) when the disk
        refuses it: at most a cut line is left, which ``done`` skips."""
        data = memoryview((json.dumps(row, default=_jsonable) + '\n').encode())
        try:
            while len(data):
                data = data[f.write(data):]
        except OSError as exc:
            if not disk_fault(exc):
                raise
            self.fault = fault_message(self.path, exc)
            return False
        return True


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(repr(x))


def write_parquet(rows: list[dict], path: pathlib.Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k != 'index', k))
    cols = {k: [r.get(k) for r in sorted(rows, key=lambda r: r['index'])] for k in keys}
    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    tmp = path.with_suffix('.tmp')
    pq.write_table(table, tmp)
    tmp.replace(path)


def software_version() -> dict:
    root = pathlib.Path(__file__).resolve()
    for parent in root.parents:
        if (parent / '.git').exists():
            try:
                rev = subprocess.run(['git', '-C', str(parent), 'describe', '--always',
                                      '--dirty'], capture_output=True, text=True,
                                     timeout=10).stdout.strip()
            except (OSError, subprocess.SubprocessError):
                rev = ''
            break
    else:
        rev = ''
    import dask
    import distributed
    return {'swarmlift': rev or 'unknown', 'python': sys.version.split()[0],
            'numpy': np.__version__, 'dask': dask.__version__,
            'distributed': distributed.__version__}


class Progress:
    """One line, rewritten: done/total, cases per minute, time left."""

    def __init__(self, total: int, already: int, quiet: bool) -> None:
        self.total, self.done, self.quiet = total, already, quiet
        self.start, self.new, self.failed = time.monotonic(), 0, 0
        self.last = 0.0

    def step(self, row: dict) -> None:
        self.done += 1
        self.new += 1
        self.failed += not row.get('success')
        now = time.monotonic()
        if self.quiet or (now - self.last < 0.5 and self.done < self.total):
            return
        self.last = now
        rate = self.new / max(now - self.start, 1e-9) * 60
        left = (self.total - self.done) / rate * 60 if rate > 0 else math.inf
        bar = '#' * int(30 * self.done / self.total)
        eta = f'{left // 60:.0f} min {left % 60:02.0f} s' if math.isfinite(left) else '?'
        sys.stderr.write(f'\r[{bar:30s}] {self.done}/{self.total}  {rate:5.1f} cases/min  '
                         f'left {eta}  not successful {self.failed}   ')
        if self.done >= self.total:
            sys.stderr.write('\n')
        sys.stderr.flush()


def client_for(args):
    import dask
    from distributed import Client, LocalCluster
    # allowed-failures: a case whose worker died is retried once. worker-saturation 1.0: a
    # worker holds only the case it runs (with the default 1.1 a one-thread worker is also
    # given the next one, and a death counts against both: an innocent case was reported as
    # KilledWorker). Both are the scheduler's settings: a scheduler of one's own
    # (--scheduler) keeps its own.
    dask.config.set({'distributed.scheduler.allowed-failures': ALLOWED_FAILURES,
                     'distributed.scheduler.worker-saturation': 1.0})
    if args.scheduler:
        return Client(args.scheduler, timeout='30s'), None
    cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                           host='127.0.0.1', dashboard_address=None,
                           silence_logs=40)
    return Client(cluster), cluster


def run_campaign(spec: Spec, out: pathlib.Path, args) -> int:
    from distributed import as_completed
    out.mkdir(parents=True, exist_ok=True)
    journal = Journal(out)
    done = journal.done() if args.resume else {}
    if not args.resume and journal.path.exists():
        print(f'campaign: error: {out} has results already: --resume to go on, or another '
              '--out', file=sys.stderr)
        return 2
    if args.resume and (out / 'spec.yaml').exists() and \
            yaml.safe_load((out / 'spec.yaml').read_text()) != spec.raw:
        print(f'campaign: error: {out} holds the results of another spec; cannot resume',
              file=sys.stderr)
        return 2
    for name, text in (('spec.yaml', yaml.safe_dump(spec.raw, sort_keys=False)),
                       ('version.json', json.dumps(software_version(), indent=1))):
        try:
            write_atomic(out / name, text)
        except OSError as exc:
            if not disk_fault(exc):
                raise
            print(f'campaign: error: {fault_message(out / name, exc)}: nothing run',
                  file=sys.stderr)
            return WRITE_FAILED
    total = spec.cases if args.cases is None else min(args.cases, spec.cases)
    todo = [i for i in range(total) if i not in done]
    print(f'campaign {spec.name}: {total} cases ({len(done)} done before), base '
          f'{spec.base.name}, seed {spec.seed}; results in {out}', flush=True)
    progress = Progress(total, total - len(todo), args.quiet)
    interrupted = False
    if todo:
        client, cluster = client_for(args)
        workers = len(client.scheduler_info()['workers'])
        print(f'campaign: dask scheduler {client.scheduler.address}, {workers} workers',
              flush=True)
        # Ctrl-C or SIGTERM: a flag the loop reads at every finished case (a KeyboardInterrupt
        # raised inside Dask's wait was lost once: the campaign ran on); a second one stops
        # at once
        stop = {'asked': False}

        def on_signal(signum, frame):
            if stop['asked']:
                raise KeyboardInterrupt
            stop['asked'] = True

        signal.signal(signal.SIGTERM, on_signal)
        signal.signal(signal.SIGINT, on_signal)
        started = time.time()
        futures = []
        try:
            with open(journal.path, 'ab', buffering=0) as f:
                futures = [client.submit(run_case, spec, i,
                                         key=f'case-{spec.name}-{spec.seed}-{i}', pure=False)
                           for i in todo]
                for fut in as_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as exc:  # noqa: BLE001 - a worker died twice (KilledWorker)
                        index = int(str(fut.key).rsplit('-', 1)[1])
                        row = {'index': index, 'success': False,
                               'error': f'{type(exc).__name__}: {exc}'}
                    row['received_at'] = time.time()  # wall clock, for bench_campaign
                    if not journal.add(f, row):
                        client.cancel(futures)
                        break
                    done[row['index']] = row
                    progress.step(row)
                    if stop['asked']:
                        raise KeyboardInterrupt
        except KeyboardInterrupt:
            interrupted = True
            client.cancel(futures)
            print(f'\ncampaign: interrupted: {len(done)} of {total} rows kept; --resume goes '
                  'on', file=sys.stderr)
        finally:
            # how long the cases took on this cluster (its start excluded): bench_campaign
            with contextlib.suppress(OSError):
                write_atomic(out / 'timing.json', json.dumps({
                    'start': started, 'end': time.time(), 'cases': progress.new,
                    'workers': workers}))
            client.close()
            if cluster is not None:
                cluster.close()
    rows = [done[i] for i in sorted(done) if i < total]
    if journal.fault is None:
        try:
            write_parquet(rows, out / 'results.parquet')
        except OSError as exc:
            if not disk_fault(exc):
                raise
            journal.fault = fault_message(out / 'results.parquet', exc)
            with contextlib.suppress(OSError):
                (out / 'results.parquet').unlink(missing_ok=True)
    if journal.fault is not None:
        print(f'\ncampaign: {journal.fault}: stopped; {len(done)} of {total} rows kept in '
              f'{journal.path}; free some space, then --resume goes on and writes '
              'results.parquet', file=sys.stderr)
        return WRITE_FAILED
    if interrupted:
        return ExitCode.INTERRUPTED
    from swarmlift_experiments.campaign_report import report
    report(out)
    if args.verify_distributed:
        return verify_distributed(spec, out, rows, args.verify_distributed)
    return 0


# fields of a summary that the lock-step ROS run must reproduce exactly
EXACT = ('final_position_error', 'final_azimuth_deg', 'final_elevation_deg',
         'final_tilt_error_deg', 'max_angular_rate', 'settle_time_position',
         'settle_time_attitude', 'min_obstacle_to_payload', 'min_obstacle_to_agents',
         'min_obstacle_to_cables', 'min_agent_separation', 'agents_lost', 'duration')


def verify_distributed(spec: Spec, out: pathlib.Path, rows: list[dict], k: int) -> int:
    """Run k of the cases again through scripts/run_mission (lock-step, real processes) and
    compare each summary with the in-process run of the same case.

    A scheduled failure is a SIGKILL of the agent's process there, which the sim declares
    lost after ``loss_timeout`` of silence, at a tick a little after the scheduled one (the
    launcher kills when it hears that sim time). So the comparison is with the in-process run
    of the case with each loss (and recovery) at the tick where the sim declared it: the law
    and the physics must then agree bit for bit. The shift is printed."""
    from swarmlift import inprocess
    good = [r for r in rows if not r.get('error')]
    rng = np.random.default_rng([spec.seed, 2**31])
    picked = [good[i] for i in sorted(rng.choice(len(good), size=min(k, len(good)),
                                                 replace=False))]
    folder = out / 'verify'
    folder.mkdir(exist_ok=True)
    bad = 0
    for row in picked:
        i = row['index']
        _, data = case_scenario(spec, i)
        scen = folder / f'case_{i}.yaml'
        scen.write_text(yaml.safe_dump(data, sort_keys=False))
        run_dir = folder / f'case_{i}'
        shutil.rmtree(run_dir, ignore_errors=True)   # an earlier verify's run of this case
        res = subprocess.run([sys.executable, '-m', 'swarmlift_bringup.launcher', str(scen),
                              '--no-record', '--quiet', '--run-dir', str(run_dir)],
                             capture_output=True, text=True)
        if res.returncode != 0:
            print(f'verify: case {i}: run_mission failed (exit {res.returncode}); see '
                  f'{run_dir}', file=sys.stderr)
            bad += 1
            continue
        done = json.loads((run_dir / 'summary.json').read_text())
        declared = failures_as_declared(done['events'])
        shifts = ', '.join(f'agent {f["agent"]} lost at {f["at"]:.2f} s (scheduled '
                           f'{s["at"]:.2f} s)' for f, s in zip(
                               declared, sorted(data.get('failures') or [],
                                                key=lambda f: (f['agent'], f['at'])),
                               strict=False))
        same_case = dict(data, failures=declared)
        ref = inprocess.run(build(same_case, f'{spec.name}-{i}')).summary.as_dict()
        diff = [f for f in EXACT if not _same(done['summary'][f], ref[f])]
        if len(declared) != len(data.get('failures') or []):
            diff.append(f'{len(declared)} losses declared, {len(data.get("failures") or [])} '
                        'scheduled')
        bad += bool(diff)
        print(f'verify: case {i}: distributed summary ' +
              ('equals the in-process one' if not diff else f'differs in {diff}') +
              (f' (losses where the sim declared them: {shifts})' if shifts else ''),
              flush=True)
    print(f'verify: {len(picked) - bad} of {len(picked)} cases equal through the ROS system')
    return 0 if not bad else 1


def failures_as_declared(events: list[dict]) -> list[dict]:
    """The scenario failures that the sim's events say happened: each loss at the sim time
    it was declared, with the recovery that followed it as restart_at."""
    out, open_ = [], {}
    for ev in sorted(events, key=lambda e: e['t']):
        if ev['kind'] == 1:      # SimEvent.AGENT_LOST
            open_[ev['agent']] = {'agent': ev['agent'], 'at': ev['t']}
            out.append(open_[ev['agent']])
        elif ev['kind'] == 2 and ev['agent'] in open_:  # AGENT_RECOVERED
            open_.pop(ev['agent'])['restart_at'] = ev['t']
    return sorted(out, key=lambda f: (f['agent'], f['at']))


def _same(a, b) -> bool:
    a, b = float(a), float(b)
    return a == b or (math.isnan(a) and math.isnan(b))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='campaign', description=__doc__.splitlines()[0])
    ap.add_argument('spec', help='campaign spec (YAML), or the name of a shipped one')
    ap.add_argument('--out', help='results folder (default: campaigns/<name>)')
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=2,
                       help='local cluster worker processes (default 2)')
    where.add_argument('--scheduler', help='a Dask scheduler address (tcp://host:port)')
    ap.add_argument('--cases', type=int, help='only the first K cases of the spec')
    ap.add_argument('--resume', action='store_true', help='skip the cases already in --out')
    ap.add_argument('--verify-distributed', type=int, metavar='K', default=0,
                    help='then run K drawn cases through the lock-step ROS system and compare')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    args = ap.parse_args(argv)
    problems = []
    if args.workers is not None and not 1 <= args.workers <= 256:
        problems.append(f'--workers must be in [1, 256], got {args.workers}')
    if args.cases is not None and args.cases < 1:
        problems.append(f'--cases must be >= 1, got {args.cases}')
    if args.verify_distributed < 0:
        problems.append('--verify-distributed must be >= 0')
    path = pathlib.Path(args.spec)
    if not path.is_file():
        shipped = share_path('swarmlift_experiments', 'campaigns', f'{path.stem}.yaml')
        path = shipped if shipped.is_file() else path
    try:
        spec = load_spec(path)
    except SpecError as exc:
        problems += [f'{path}: {e}' for e in exc.errors]
        spec = None
    if problems:
        for p in problems:
            print(f'campaign: error: {p}', file=sys.stderr)
        return 2
    from swarmlift_sandbox import isolation
    isolation.ensure_isolated(shared=False)  # the cluster talks on loopback only
    out = pathlib.Path(args.out or f'campaigns/{spec.name}')
    return run_campaign(spec, out, args)


if __name__ == '__main__':
    sys.exit(main())
