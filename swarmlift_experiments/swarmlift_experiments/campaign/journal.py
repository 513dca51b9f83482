"""Keep the rows of a campaign: the journal of finished rows, the Parquet table, the version."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys

import numpy as np

from swarmlift.files import (
    atomic_path,
    disk_fault,
    fault_message,
    json_text,
)


class Journal:
    """Finished rows, one JSON line each, as they come (what Ctrl-C and a crash keep)."""

    def __init__(self, out: pathlib.Path) -> None:
        self.path = out / 'rows.jsonl'
        self.fault: str | None = None   # why the disk refused a row: the campaign stops

    def done(self) -> dict[int, dict]:
        """Return the rows written so far by case index (a cut line is skipped)."""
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
        """Append ``row`` to the journal ``f``; return False (and set ``fault``) when refused.

        The journal is unbuffered: at most a cut line is left, which ``done`` skips.
        """
        data = memoryview((json_text(row) + '\n').encode())
        try:
            while len(data):
                data = data[f.write(data):]
        except OSError as exc:
            if not disk_fault(exc):
                raise
            self.fault = fault_message(self.path, exc)
            return False
        return True


def write_parquet(rows: list[dict], path: pathlib.Path) -> None:
    """Write the rows as a Parquet table, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k != 'index', k))
    cols = {k: [r.get(k) for r in sorted(rows, key=lambda r: r['index'])] for k in keys}
    table = pa.table({k: pa.array(v) for k, v in cols.items()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


def software_version() -> dict:
    """Return the software version of the campaign: git revision and library versions."""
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


def same_value(a, b) -> bool:
    """Return whether two row values are equal, two NaNs (or NaN and null) counting as equal."""
    if a is None or b is None:   # JSON holds a NaN as null
        a, b = (math.nan if a is None else a), (math.nan if b is None else b)
    try:
        fa, fb = float(a), float(b)
    except (TypeError, ValueError):
        return a == b
    return fa == fb or (math.isnan(fa) and math.isnan(fb))
