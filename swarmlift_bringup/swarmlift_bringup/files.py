"""Files that other processes read while a run is live, and the folders outputs go to.

The launcher rewrites ``pids.json`` whenever a process starts or ends, and scripts
(kill_agent, start_agent, record) and tests poll it. A plain ``write_text`` truncates the
file first, so a reader can see it empty; :func:`write_atomic` writes a sibling and renames
it over the target, which POSIX makes atomic for readers.
"""

from __future__ import annotations

import os
import pathlib


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` with ``text`` so that a concurrent reader sees the old or the new file."""
    path = pathlib.Path(path)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    with open(tmp, 'w') as f:
        f.write(text)
        f.flush()
    os.replace(tmp, path)


def folder_problem(folder: str | os.PathLike) -> str | None:
    """Why nothing can be written in ``folder`` (None: it can; it then exists): checked before
    the work whose output goes there, not after it."""
    folder = pathlib.Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f'.writable.{os.getpid()}'
        probe.touch()
        probe.unlink()
    except OSError as exc:
        return f'cannot write in {folder} ({exc.strerror})'
    return None
