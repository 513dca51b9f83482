"""Run a campaign's cases on a Dask cluster, with progress, retries and resume."""

from __future__ import annotations

import contextlib
import math
import pathlib
import signal
import sys
import time

import yaml

from swarmlift.exitcodes import ExitCode
from swarmlift.files import (
    disk_fault,
    fault_message,
    json_text,
    write_atomic,
    write_failed,
)
from swarmlift_experiments.campaign.case import run_case
from swarmlift_experiments.campaign.journal import Journal, software_version, write_parquet
from swarmlift_experiments.campaign.spec import Spec
from swarmlift_experiments.campaign.verify import verify_distributed

ALLOWED_FAILURES = 1   # a case whose worker dies is run once more, elsewhere


class Progress:
    """One line, rewritten: done/total, cases per minute, time left."""

    def __init__(self, total: int, already: int, quiet: bool) -> None:
        self.total, self.done, self.quiet = total, already, quiet
        self.start, self.new, self.failed = time.monotonic(), 0, 0
        self.last = 0.0

    def step(self, row: dict) -> None:
        """Count a finished row and print the progress line when due."""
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
    """Return a Dask client: the --scheduler's, else a local cluster of --workers."""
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


def _prepare(spec: Spec, out: pathlib.Path, args, journal: Journal) -> int | None:
    """Check ``out`` for a new or resumed campaign and write its spec and version there."""
    if not args.resume and journal.path.exists():
        print(f'campaign: error: {out} has results already: --resume to go on, or another '
              '--out', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.resume and (out / 'spec.yaml').exists() and \
            yaml.safe_load((out / 'spec.yaml').read_text()) != spec.raw:
        print(f'campaign: error: {out} holds the results of another spec; cannot resume',
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    for name, text in (('spec.yaml', yaml.safe_dump(spec.raw, sort_keys=False)),
                       ('version.json', json_text(software_version(), indent=1))):
        try:
            write_atomic(out / name, text)
        except OSError as exc:
            return write_failed('campaign', out / name, exc, ': nothing run')
    return None


def _stop_flag() -> dict:
    """Make Ctrl-C and SIGTERM set a flag the loop reads at each case; a second one stops."""
    # a KeyboardInterrupt raised inside Dask's wait can be lost: the loop must see a flag
    stop = {'asked': False}

    def on_signal(signum, frame):
        if stop['asked']:
            raise KeyboardInterrupt
        stop['asked'] = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    return stop


def _run_cases(spec: Spec, out: pathlib.Path, args, todo: list[int], journal: Journal,
               done: dict, progress: Progress) -> bool:
    """Run the cases ``todo`` on Dask, journaling each row; return whether interrupted."""
    from distributed import as_completed
    client, cluster = client_for(args)
    workers = len(client.scheduler_info()['workers'])
    print(f'campaign: dask scheduler {client.scheduler.address}, {workers} workers',
          flush=True)
    stop = _stop_flag()
    started = time.time()
    futures = []
    interrupted = False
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
        print(f'\ncampaign: interrupted: {len(done)} of {progress.total} rows kept; --resume '
              'goes on', file=sys.stderr)
    finally:
        # how long the cases took on this cluster (its start excluded): bench_campaign
        with contextlib.suppress(OSError):
            write_atomic(out / 'timing.json', json_text({
                'start': started, 'end': time.time(), 'cases': progress.new,
                'workers': workers}))
        client.close()
        if cluster is not None:
            cluster.close()
    return interrupted


def _write_results(rows: list[dict], out: pathlib.Path, journal: Journal) -> None:
    """Write results.parquet unless the journal met a full disk; a refusal is a fault."""
    if journal.fault is None:
        try:
            write_parquet(rows, out / 'results.parquet')
        except OSError as exc:
            if not disk_fault(exc):
                raise
            journal.fault = fault_message(out / 'results.parquet', exc)
            with contextlib.suppress(OSError):
                (out / 'results.parquet').unlink(missing_ok=True)


def run_campaign(spec: Spec, out: pathlib.Path, args) -> int:
    """Run every case not done yet on Dask, keeping each row; return the exit code."""
    out.mkdir(parents=True, exist_ok=True)
    journal = Journal(out)
    done = journal.done() if args.resume else {}
    code = _prepare(spec, out, args, journal)
    if code is not None:
        return code
    total = spec.cases if args.cases is None else min(args.cases, spec.cases)
    todo = [i for i in range(total) if i not in done]
    print(f'campaign {spec.name}: {total} cases ({len(done)} done before), base '
          f'{spec.base.name}, seed {spec.seed}; results in {out}', flush=True)
    progress = Progress(total, total - len(todo), args.quiet)
    interrupted = bool(todo) and _run_cases(spec, out, args, todo, journal, done, progress)
    rows = [done[i] for i in sorted(done) if i < total]
    _write_results(rows, out, journal)
    if journal.fault is not None:
        print(f'\ncampaign: {journal.fault}: stopped; {len(done)} of {total} rows kept in '
              f'{journal.path}; free some space, then --resume goes on and writes '
              'results.parquet', file=sys.stderr)
        return ExitCode.WRITE_FAILED
    if interrupted:
        return ExitCode.INTERRUPTED
    from swarmlift_experiments.campaign.report import report
    try:
        report(out)
    except OSError as exc:
        return write_failed('campaign', out, exc, ': the rows and results.parquet are kept; '
                            'scripts/campaign-report writes the report once there is room')
    if args.verify_distributed:
        return verify_distributed(spec, out, rows, args.verify_distributed)
    return ExitCode.OK
