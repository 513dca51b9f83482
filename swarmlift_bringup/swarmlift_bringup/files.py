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
    """Why nothing can be written in ``folder`` (None: it can): checked before the work whose
    output goes there, not after it. Makes nothing: a folder still to be made is checked in
    its nearest existing parent (the writer makes it, ``make_folder``)."""
    folder = pathlib.Path(folder).absolute()
    where = next(a for a in (folder, *folder.parents) if a.exists())
    if not where.is_dir():
        return f'cannot write in {folder} ({where} is not a folder)'
    try:
        probe = where / f'.writable.{os.getpid()}'
        probe.touch()
        probe.unlink()
    except OSError as exc:
        return f'cannot write in {folder} ({exc.strerror})'
    return None


def make_folder(path: str | os.PathLike) -> pathlib.Path:
    """The folder of the output file ``path``, made if need be; returns ``path``."""
    path = pathlib.Path(path)
    path.absolute().parent.mkdir(parents=True, exist_ok=True)
    return path
