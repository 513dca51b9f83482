"""Read every input file the same way; stop cleanly when an output cannot be written.

Files in and out: every input file read the same way, every output written so that a full
or read-only disk stops the work cleanly instead of with a traceback.

Inputs (scenarios, campaign specs, key files, parameter files) go through :func:`read_text`:
a missing file, a folder, a FIFO, a file too large or bytes that are not UTF-8 each raise an
:class:`InputError` of one line naming the file (and the line and column where there is one).
:func:`yaml_problem` makes PyYAML's several-line errors one line of the same kind.

Outputs: :func:`write_atomic` for the files other processes poll (a reader sees the old or the
new file, never a torn one, and no ``.tmp`` is left when the write fails), :func:`atomic_path`
for what a library writes itself (arrays, figures, animations); :func:`json_text` for every
JSON file, strict JSON that any parser reads (NaN and infinities become ``null``);
:func:`disk_fault` tells a full or read-only disk from a bug; :class:`Reserve` holds space
that a writer frees to finish what it began (a bag's summary) once the disk is full.

This module does not import rclpy.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import pathlib
import resource
import stat
import sys

import yaml

from swarmlift.exitcodes import ExitCode

MAX_INPUT = 4 << 20
# open files each process of a mission may need: a node takes about 14 (Python, rclpy, Fast DDS
# sockets), the launcher as many; the soft limit is raised to this where the hard one allows
OPEN_FILES = 64   # bytes: no scenario, spec, key or parameter file comes near this
# errno values that are the disk's fault, not the program's: the work stops cleanly
DISK_FAULTS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EIO, errno.EFBIG})


class InputError(ValueError):
    """An input file that cannot be read as text: ``path`` and one line of ``reason``."""

    def __init__(self, path: str | os.PathLike, reason: str) -> None:
        self.path, self.reason = str(path), reason
        super().__init__(f'{path}: {reason}')


class InvalidContent(ValueError):
    """A file that was read but whose content is refused; ``errors`` lists every problem."""

    def __init__(self, source: str, errors: list[str]) -> None:
        self.errors = errors
        super().__init__(f'{source}: ' + '; '.join(errors))


def missing_reason(path: str | os.PathLike, what: str = 'file') -> str:
    """Return why ``path`` does not exist, in words: nothing there, or a dangling link or loop."""
    p = pathlib.Path(path)
    try:
        os.stat(p)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return f'a loop of symbolic links, not a {what}'
        if p.is_symlink():
            return f'a symbolic link to nothing ({os.readlink(p)}), not a {what}'
        return f'no such {what}'
    return f'no such {what}'


def check_input(path: str | os.PathLike, what: str = 'file',
                limit: int = MAX_INPUT) -> os.stat_result:
    """Return the stat of the regular, readable file ``path``; raise InputError otherwise."""
    p = pathlib.Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(p, missing_reason(p, what)) from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(p, missing_reason(p, what)) from None
        raise InputError(p, f'cannot read this {what} ({exc.strerror})') from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(p, f'a folder, not a {what}')
    if not stat.S_ISREG(st.st_mode):
        raise InputError(p, f'not a regular file (a FIFO, socket or device), not a {what}')
    if st.st_size > limit:
        raise InputError(p, f'{st.st_size} bytes, more than a {what} may hold ({limit})')
    if not os.access(p, os.R_OK):
        raise InputError(p, f'cannot read this {what} (permission denied)')
    return st


def read_text(path: str | os.PathLike, what: str = 'file', limit: int = MAX_INPUT) -> str:
    """Return the UTF-8 text of the regular file ``path``; raise InputError otherwise."""
    p = pathlib.Path(path)
    check_input(p, what, limit)
    try:
        with open(p, 'rb') as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise InputError(p, f'cannot read this {what} ({exc.strerror})') from None
    if len(data) > limit:   # grew since the stat
        raise InputError(p, f'more than {limit} bytes, more than a {what} may hold')
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        line = data.count(b'\n', 0, exc.start) + 1
        column = exc.start - (data.rfind(b'\n', 0, exc.start) + 1) + 1
        raise InputError(p, f'line {line}, column {column}: byte 0x{data[exc.start]:02x} is '
                         'not UTF-8 (save the file as UTF-8)') from None


def yaml_problem(exc: yaml.YAMLError) -> str:
    """Return PyYAML's error as one line: where (line, column) and what."""
    mark = getattr(exc, 'problem_mark', None) or getattr(exc, 'context_mark', None)
    what = ' '.join(str(getattr(exc, 'problem', None) or exc).split())
    context = getattr(exc, 'context', None)
    if context and getattr(exc, 'problem', None):
        what = f'{what} ({" ".join(context.split())})'
    where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark is not None else ''
    return f'{where}not valid YAML: {what}'


def read_yaml(path: str | os.PathLike, what: str = 'YAML file', limit: int = MAX_INPUT):
    """Return the data of the YAML file ``path`` (safe loader); raise InputError otherwise."""
    text = read_text(path, what, limit)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputError(path, yaml_problem(exc)) from None


def open_files_problem(need: int = OPEN_FILES) -> str | None:
    """Raise the open-file limit to ``need`` where the hard limit allows; return why not.

    Only when the limit is lower than ``need``; children inherit it. None when nothing is
    wrong.
    """
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= need:
        return None
    if hard != resource.RLIM_INFINITY and hard < need:
        return f'the open-file limit (ulimit -n) is {soft}, at most {hard}; each process of ' \
            f'a mission needs {need}: raise it (ulimit -n 1024) and run again'
    resource.setrlimit(resource.RLIMIT_NOFILE, (need, hard))
    return None


# --- outputs --------------------------------------------------------------------------------

def disk_fault(exc: BaseException) -> bool:
    """Whether ``exc`` is the disk's fault (full, read-only, failing), not the program's."""
    return isinstance(exc, OSError) and exc.errno in DISK_FAULTS


def free_bytes(path: str | os.PathLike) -> int:
    """Return the bytes a writer may still put on the filesystem of ``path``.

    What an unprivileged writer may use, on the filesystem of the nearest existing folder;
    -1 when that cannot be read.
    """
    where = pathlib.Path(path).absolute()
    where = next((a for a in (where, *where.parents) if a.exists()), where)
    try:
        st = os.statvfs(where)
    except OSError:
        return -1
    return st.f_bavail * st.f_frsize


def write_failed(prog: str, path: str | os.PathLike, exc: OSError, then: str = '') -> int:
    """Say in one line that the disk refused ``path``, and return exit code 5 (WRITE_FAILED).

    A command's answer to an OSError of a write: one the disk is not to blame for is raised
    again. ``then`` follows the fault in the line (what was kept, what to do).
    """
    if not disk_fault(exc):
        raise exc
    print(f'{prog}: error: {fault_message(path, exc)}{then}', file=sys.stderr)
    return ExitCode.WRITE_FAILED


def megabytes(size: int) -> str:
    """Format a byte count for a person: ``'3.2 MB'``."""
    return 'unknown' if size < 0 else f'{size / 1e6:.1f} MB' if size >= 100_000 else \
        f'{size / 1e3:.1f} kB'


def fault_message(path: str | os.PathLike, exc: OSError) -> str:
    """Return one line: which file could not be written, why, and the space left there."""
    return f'cannot write {path}: {exc.strerror or exc} ({megabytes(free_bytes(path))} free ' \
        'on its filesystem)'


def json_text(obj, **kwargs) -> str:
    """Return ``obj`` as strict JSON: a float that is not finite becomes ``null``.

    Python's json writes NaN and Infinity, which strict parsers (a browser's JSON.parse, jq)
    refuse; numpy scalars and arrays become numbers and lists.
    """
    return json.dumps(_strict(obj), allow_nan=False, **kwargs)


def _strict(x):
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_strict(v) for v in x]
    if hasattr(x, 'tolist') and not isinstance(x, (str, bytes)):   # numpy scalar or array
        return _strict(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ''):
    """Give a hidden temporary path beside ``path``, renamed to it once the block succeeds.

    For outputs a library writes itself (numpy, matplotlib): a failure (a full disk) leaves
    neither a partial file nor the temporary one. ``suffix`` is the name's ending a writer
    needs (``'.npz'``, ``'.png'``), which it would otherwise append itself.
    """
    path = pathlib.Path(path)
    tmp = path.with_name(f'.{path.stem}.{os.getpid()}.tmp{suffix or path.suffix}')
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        with _quiet():
            tmp.unlink(missing_ok=True)


def write_atomic(path: str | os.PathLike, text: str) -> None:
    """Replace ``path`` with ``text`` so that a concurrent reader sees the old or the new file.

    On a full disk, a new text no longer than the old one is written over it in place, padded
    with spaces (which JSON and YAML readers ignore): overwriting allocated blocks needs no
    space. Raises the OSError when neither works; no temporary file is left either way.
    """
    path = pathlib.Path(path)
    tmp = path.with_name(f'.{path.name}.{os.getpid()}.tmp')
    try:
        with open(tmp, 'w') as f:
            f.write(text)
            f.flush()
        os.replace(tmp, path)
        return
    except OSError as exc:
        with _quiet():
            tmp.unlink(missing_ok=True)
        if exc.errno not in (errno.ENOSPC, errno.EDQUOT) or not _overwrite(path, text):
            raise


def _overwrite(path: pathlib.Path, text: str) -> bool:
    """Write ``text`` over an existing file in place; return whether it fit.

    Padded to the old length; False when it does not fit or cannot be written.
    """
    data = text.encode()
    try:
        fd = os.open(path, os.O_WRONLY)
    except OSError:
        return False
    try:
        size = os.fstat(fd).st_size
        if len(data) > size:
            return False
        os.pwrite(fd, data + b' ' * (size - len(data)), 0)
        return True
    except OSError:
        return False
    finally:
        os.close(fd)


class _quiet:
    """Ignore OSError in a clean-up that must not hide the error being handled."""

    def __enter__(self) -> None:
        return None

    def __exit__(self, kind, exc, tb) -> bool:
        return kind is not None and issubclass(kind, OSError)


def folder_problem(folder: str | os.PathLike, need: int = 0) -> str | None:
    """Return why nothing (or not ``need`` bytes) can be written in ``folder``; None: it can.

    Checked before the work whose output goes there, not after it. Makes nothing: a folder
    still to be made is checked in its nearest existing parent (the writer makes it,
    ``make_folder``).
    """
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
    free = free_bytes(where)
    if 0 <= free < need:
        return f'{megabytes(free)} free on the filesystem of {where}; this needs at least ' \
            f'{megabytes(need)}: free some space or write elsewhere'
    return None


def make_folder(path: str | os.PathLike) -> pathlib.Path:
    """Make the folder of the output file ``path`` if need be; return ``path``."""
    path = pathlib.Path(path)
    path.absolute().parent.mkdir(parents=True, exist_ok=True)
    return path


def reserve_path(path: str | os.PathLike) -> pathlib.Path:
    """Return the hidden file that holds the reserve of the file at ``path``."""
    path = pathlib.Path(path)
    return path.with_name(f'.{path.name}.reserve')


class Reserve:
    """Hold space on a filesystem for a writer to finish with when the disk is full.

    The space is a hidden file, freed when the disk is full so that a writer can still finish
    (a bag's last chunk and summary, a run's last records).
    """

    def __init__(self, path: str | os.PathLike, size: int) -> None:
        self.path = pathlib.Path(path)
        self.size = 0
        try:
            fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        except OSError:
            return
        try:
            _allocate(fd, size)
            self.size = size
        except OSError:   # no room even for the reserve: hold nothing
            self.release()
        finally:
            os.close(fd)

    def release(self) -> bool:
        """Free the space; return whether any was freed."""
        held, self.size = self.size, 0
        try:
            self.path.unlink(missing_ok=True)
        except OSError:   # a read-only disk: nothing to gain
            return False
        return held > 0


def _allocate(fd: int, size: int) -> None:
    try:
        os.posix_fallocate(fd, 0, size)
    except OSError as exc:
        if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
            raise
        block = b'\0' * (1 << 16)
        for start in range(0, size, len(block)):
            os.write(fd, block[:size - start])


class ReservedFile:
    """Write a binary file that frees its reserve when the disk fills, to finish cleanly.

    A binary output file that keeps a :class:`Reserve` beside it: the first write that
    finds the disk full frees the reserve and is tried again, so the writer can close what it
    began; ``fault`` then holds the one-line reason, and the writer is to stop.
    """

    def __init__(self, path: str | os.PathLike, reserve: int, exclusive: bool = True) -> None:
        self.path = pathlib.Path(path)
        self._file = open(self.path, 'xb' if exclusive else 'wb', buffering=0)
        self.reserve = Reserve(reserve_path(self.path), reserve)
        self.fault: str | None = None

    def write(self, data) -> int:
        """Write all of ``data``; on a full disk, free the reserve and try once more."""
        view = memoryview(data).cast('B')
        while len(view):
            try:
                done = self._file.write(view)
            except OSError as exc:
                if not disk_fault(exc):
                    raise
                if self.fault is None:
                    self.fault = fault_message(self.path, exc)
                if not self.reserve.release():
                    raise
                continue
            view = view[done:]
        return len(data)

    def flush(self) -> None:
        """Do nothing: every write goes to the file at once."""

    def tell(self) -> int:
        """Return the position in the file."""
        return self._file.tell()

    def close(self) -> None:
        """Close the file and free the reserve."""
        try:
            self._file.close()
        finally:
            self.reserve.release()


class LossyStream:
    """Write text, dropping what a full or read-only disk refuses.

    A text stream (a node's stdout or stderr, its log file) that drops what a full or
    read-only disk refuses instead of raising: a lost log line must not end a node.
    """

    def __init__(self, stream) -> None:
        self._stream = stream
        self.dropped = 0

    def write(self, text: str) -> int:
        """Write ``text``; count it as dropped when the disk refuses it."""
        try:
            return self._stream.write(text)
        except OSError as exc:
            if not disk_fault(exc):
                raise
            self.dropped += 1
            return len(text)

    def flush(self) -> None:
        """Flush; drop what the disk refuses."""
        try:
            self._stream.flush()
        except OSError as exc:
            if not disk_fault(exc):
                raise
            self.dropped += 1

    def __getattr__(self, name):
        return getattr(self._stream, name)


def copy_room(src: str | os.PathLike, dst_folder: str | os.PathLike) -> str | None:
    """Return why a copy of ``src`` may not fit in ``dst_folder`` (None: it fits)."""
    size = os.stat(src).st_size
    free = free_bytes(dst_folder)
    if 0 <= free < size + (1 << 20):
        return f'{megabytes(free)} free, the copy needs up to {megabytes(size)}'
    return None

