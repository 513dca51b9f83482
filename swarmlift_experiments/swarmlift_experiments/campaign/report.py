"""campaign-report: the report of a campaign, from its results alone.

    scripts/campaign-report DIR

Reads ``DIR/results.parquet`` (and ``DIR/spec.yaml``) and writes ``DIR/report.md``: the success
rate with its 95 % Wilson interval, overall and by factor (every drawn value: each value of a
discrete one, quantile bins of a continuous one), the failure rate of every criterion, the
errors; and PNGs: success against each factor, the distributions of the final position error
and of the clearance.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys

import numpy as np

from swarmlift.exitcodes import ExitCode
from swarmlift.files import atomic_path, write_atomic, write_failed
from swarmlift_experiments.campaign.case import FAILURE_MODES, clearance
from swarmlift_experiments.campaign.journal import same_value
from swarmlift_experiments.campaign.spec import grids_of

Z95 = 1.959963984540054
BINS = 5


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Return the Wilson score interval of k successes in n trials."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # exact at the ends (k = 0: lower bound 0; k = n: upper bound 1), not rounded off
    return (0.0 if k == 0 else max(0.0, centre - half)), \
        (1.0 if k == n else min(1.0, centre + half))


def load_rows(out: pathlib.Path) -> list[dict]:
    """Return the rows of a campaign's results.parquet."""
    import pyarrow.parquet as pq
    return pq.read_table(out / 'results.parquet').to_pylist()


def factors(rows: list[dict]) -> list[str]:
    """Return the drawn values that vary across the rows and can be grouped."""
    keys = sorted({k for r in rows for k in r if k.startswith('p.')})
    out = []
    for k in keys:
        vals = [r.get(k) for r in rows if r.get(k) is not None]
        if vals and all(isinstance(v, (int, float, bool, str)) for v in vals) and \
                len(set(vals)) > 1:
            out.append(k)
    return out


def groups(rows: list[dict], key: str) -> list[tuple[str, list[dict]]]:
    """(label, rows) per value of a discrete factor, or per quantile bin of a continuous one."""
    vals = [r.get(key) for r in rows]
    distinct = sorted({v for v in vals if v is not None}, key=lambda v: (str(type(v)), v))
    numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in distinct)
    # a value per group where values repeat (grids, choices, counts), else quantile bins
    if not numeric or (len(distinct) <= 8 and len(distinct) <= len(rows) / 2):
        return [(str(v), [r for r in rows if r.get(key) == v]) for v in distinct]
    x = np.array([float(v) for v in vals if v is not None])
    edges = np.unique(np.quantile(x, np.linspace(0, 1, BINS + 1)))
    out = []
    for j in range(len(edges) - 1):
        lo, hi = edges[j], edges[j + 1]
        last = j == len(edges) - 2
        members = [r for r in rows if r.get(key) is not None and
                   (lo <= r[key] < hi or (last and r[key] == hi))]
        out.append((f'[{lo:.3g}, {hi:.3g}{"]" if last else ")"}', members))
    return out


def _worst(members: list[dict], field: str) -> float:
    vals = [r[field] for r in members if isinstance(r.get(field), float) and
            not math.isnan(r[field])]
    return max(vals) if vals else math.nan


def what_failed(members: list[dict]) -> str:
    """Return how often each failure mode shows among the unsuccessful ``members``."""
    failed = [r for r in members if not r.get('success')]
    counts = {mode: sum(bool(r.get(f'fail.{mode}')) for r in failed) for mode in FAILURE_MODES}
    # a run that raised has no summary: the physics blew up (or the case was refused)
    counts['raised'] = sum(bool(r.get('error')) for r in failed)
    text = ', '.join(f'{mode.replace("_", " ")} {c}' for mode, c in counts.items() if c)
    crits = sorted({k for r in failed for k in r if k.startswith('ok.')})
    missed = ', '.join(f'{c[3:]} {n}' for c in crits
                       if (n := sum(r.get(c) is False for r in failed)))
    if missed:
        text = f'{text}; missed {missed}' if text else f'missed {missed}'
    return text or '-'



def rate_line(label: str, members: list[dict]) -> str:
    """Return a report line: the success rate of ``members`` with its 95 % interval."""
    k = sum(bool(r.get('success')) for r in members)
    n = len(members)
    lo, hi = wilson(k, n)
    return f'| {label} | {n} | {k} | {100 * k / n if n else math.nan:.1f} % | ' \
        f'{100 * lo:.1f}-{100 * hi:.1f} % | {_worst(members, "s.final_position_error"):.2f} | ' \
        f'{_worst(members, "s.final_tilt_error_deg"):.1f} | {what_failed(members)} |'


def report(out: pathlib.Path) -> str:
    """Write the campaign's report.md and plots from its results; return the report."""
    import yaml
    out = pathlib.Path(out)
    rows = load_rows(out)
    spec = yaml.safe_load((out / 'spec.yaml').read_text()) if (out / 'spec.yaml').exists() \
        else {}
    head = '| group | cases | successful | rate | 95 % Wilson | worst final error (m) | ' \
        'worst tilt error (deg) | what failed |\n|---|---|---|---|---|---|---|---|'
    lines = [f'# Campaign {spec.get("name", out.name)}', '',
             f'base scenario `{spec.get("base")}`, seed {spec.get("seed")}, {len(rows)} cases; '
             f'success: {spec.get("success")}', '', '## Overall', '', head,
             rate_line('all', rows), '']
    errors = [r for r in rows if r.get('error')]
    crits = sorted({k for r in rows for k in r if k.startswith('ok.')})
    if crits:
        lines += ['## Criteria', '', '| criterion | cases that fail it |', '|---|---|']
        for c in crits:
            fail = sum(r.get(c) is False for r in rows)
            lines.append(f'| {c[3:]} | {fail} of {len(rows)} |')
        lines.append('')
    lines += [f'Cases that raised: {len(errors)}'] + \
        [f'- case {r["index"]}: {r["error"]}' for r in errors[:20]] + ['']
    facs = factors(rows)
    crossed = [f'p.{k}' for k, _ in grids_of(spec.get('vary') or {}) if f'p.{k}' in facs]
    if len(crossed) > 1:   # every cell of the grids crossed: base x law x factor, say
        names = ', '.join(k[2:] for k in crossed)
        lines += [f'## By {names}', '', head.replace('| group |', f'| {names} |', 1)]
        cells: dict = {}
        for r in rows:
            cells.setdefault(tuple(r.get(k) for k in crossed), []).append(r)
        for cell in sorted(cells, key=lambda c: [(str(type(v)), v) for v in c]):
            lines.append(rate_line(' / '.join(map(str, cell)), cells[cell]))
        lines.append('')
    for key in facs:
        lines += [f'## By {key[2:]}', '', head]
        lines += [rate_line(label, members) for label, members in groups(rows, key)]
        lines.append('')
    plots = _plots(out, rows, facs)
    lines += ['## Plots', ''] + [f'![{p.stem}]({p.name})' for p in plots] + ['']
    text = '\n'.join(lines)
    write_atomic(out / 'report.md', text)
    print(text)
    return text


def _plots(out: pathlib.Path, rows: list[dict], facs: list[str]) -> list[pathlib.Path]:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    made = []
    for key in facs:
        gs = groups(rows, key)
        labels = [g[0] for g in gs]
        rates, los, his = [], [], []
        for _, members in gs:
            k, n = sum(bool(r.get('success')) for r in members), len(members)
            lo, hi = wilson(k, n)
            rates.append(k / n if n else math.nan)
            los.append(lo)
            his.append(hi)
        fig, ax = plt.subplots(figsize=(6, 3.5))
        x = np.arange(len(labels))
        r = np.array(rates)
        ax.errorbar(x, r, yerr=np.clip([r - np.array(los), np.array(his) - r], 0, 1), fmt='o',
                    capsize=4)
        ax.set_xticks(x, labels, rotation=30, ha='right')
        ax.set_ylim(-0.05, 1.05)
        ax.set_ylabel('success rate (95 % Wilson)')
        ax.set_xlabel(key[2:])
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f'success_by_{key[2:].replace(".", "_")}.png'
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        made.append(path)
    for field, xlabel in (('s.final_position_error', 'final position error, m'),
                          ('clearance', 'min clearance to obstacles, m')):
        if field == 'clearance':
            vals = [c for c in (clearance(lambda f, r=r: r.get(f's.{f}')) for r in rows)
                    if not math.isnan(c)]
        else:
            vals = [r[field] for r in rows if r.get(field) is not None and
                    math.isfinite(r[field])]
        if not vals:
            continue
        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.hist(vals, bins=30)
        ax.set_xlabel(xlabel)
        ax.set_ylabel('cases')
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = out / f'hist_{field.split(".")[-1]}.png'
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=110)
        plt.close(fig)
        made.append(path)
    return made


# what a row holds that depends on the machine, the load or the worker, not on the case
VOLATILE = frozenset({'wall_s', 'worker_pid', 's.real_time_factor', 'traceback',
                      'received_at'})


def compare(a: pathlib.Path, b: pathlib.Path) -> list[str]:
    """Return how two result sets differ, case by case, beyond the VOLATILE fields.

    Empty: the same cases with the same values.
    """
    rows_a = {r['index']: r for r in load_rows(a)}
    rows_b = {r['index']: r for r in load_rows(b)}
    out = [f'case {i}: only in {a if i in rows_a else b}'
           for i in sorted(set(rows_a) ^ set(rows_b))]
    for i in sorted(set(rows_a) & set(rows_b)):
        ra, rb = rows_a[i], rows_b[i]
        for key in sorted((set(ra) | set(rb)) - VOLATILE):
            if not same_value(ra.get(key), rb.get(key)):
                out.append(f'case {i}: {key} {ra.get(key)!r} != {rb.get(key)!r}')
    return out


def main(argv: list[str] | None = None) -> int:
    """Write a campaign's report, or compare two result sets (``scripts/campaign-report``)."""
    ap = argparse.ArgumentParser(prog='campaign-report', description=__doc__.splitlines()[0])
    ap.add_argument('dir', help='a campaign results folder (holds results.parquet)')
    ap.add_argument('--compare', metavar='DIR2', help='instead of a report: check that DIR2 '
                    'holds the same cases with the same values (all but ' +
                    ', '.join(sorted(VOLATILE)) + '); exit 1 and list what differs if not')
    args = ap.parse_args(argv)
    for d in [args.dir] + ([args.compare] if args.compare else []):
        if not (pathlib.Path(d) / 'results.parquet').is_file():
            print(f'campaign-report: error: no results.parquet in {d}', file=sys.stderr)
            return ExitCode.BAD_INPUT
    if args.compare:
        diffs = compare(pathlib.Path(args.dir), pathlib.Path(args.compare))
        for line in diffs[:50]:
            print(line)
        n = len(load_rows(pathlib.Path(args.dir)))
        print(f'{len(diffs)} differences' + (' (first 50 shown)' if len(diffs) > 50 else '')
              if diffs else f'identical: {n} cases, every field but the volatile ones')
        return ExitCode.FAILED if diffs else ExitCode.OK
    try:
        report(pathlib.Path(args.dir))
    except OSError as exc:
        return write_failed('campaign-report', args.dir, exc)
    return ExitCode.OK


if __name__ == '__main__':
    sys.exit(main())
