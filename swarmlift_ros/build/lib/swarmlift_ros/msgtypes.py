"""Facts about ROS message types from their installed definitions (``share/<pkg>/msg``).

The schema text a bag or a Foxglove channel carries, the RIHS01 type hash rosbag2 records, and
where a type's time stamp lies in its CDR bytes (the log time of a recorded message).
This module does not import rclpy.
"""

from __future__ import annotations

import functools
import json
import pathlib
import re
import struct

from swarmlift_ros.share import share_path

SEPARATOR = '=' * 80   # between the nested definitions of a ros2msg schema
PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
              'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}


def _msg_file(type_name: str) -> pathlib.Path:
    pkg, _, name = _split(type_name)
    return share_path(pkg, 'msg', f'{name}.msg')


def _split(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    raise ValueError(f'not a ROS type name: {type_name!r}')


def _nested(text: str, pkg: str) -> list[str]:
    """Types of the fields of a .msg text, as pkg/Type, in order of appearance."""
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or '=' in tokens[1] or (len(tokens) > 2 and tokens[2].startswith('=')):
            continue  # a constant
        base = re.sub(r'\[.*\]$', '', tokens[0])
        base = re.sub(r'<=\d+$', '', base)
        if base in PRIMITIVES:
            continue
        out.append(base if '/' in base else f'{pkg}/{base}')
    return out


@functools.cache   # read from the installed .msg files, which do not change in a process
def stamp_offset(type_name: str) -> int | None:
    """Return where a message type's leading stamp lies in its CDR bytes, or None.

    Where the time a message of this type starts with is, in its CDR bytes: 4 (after the
    encapsulation) when its first field is a std_msgs/Header or a builtin_interfaces/Time
    (rosgraph_msgs/Clock); 8 when its first field is a sequence of such messages
    (visualization_msgs/MarkerArray: the first marker's stamp, when there is one); else None.
    """
    pkg, _, _ = _split(type_name)
    for line in _msg_file(type_name).read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line and '=' not in line:   # the first field (constants come before it or not)
            field = line.split()[0]
            seq = field.endswith('[]')   # an unbounded sequence: its count, then its items
            base = re.sub(r'<=\d+$', '', re.sub(r'\[.*\]$', '', field))
            if base in PRIMITIVES or field.endswith(']') and not seq:
                return None
            full = base if '/' in base else f'{pkg}/{base}'
            if full in ('std_msgs/Header', 'builtin_interfaces/Time'):
                return None if seq else 4
            return 8 if seq and stamp_offset(full) == 4 else None
    return None


def leading_stamp_ns(cdr: bytes, offset: int = 4) -> int:
    """Return the time (ns) at ``offset`` of a serialized message; 0 when it is too short.

    ``offset`` is the type's ``stamp_offset``; CDR: int32 sec, uint32 nanosec in the byte order the
    encapsulation names. Too short: an empty sequence.
    """
    if len(cdr) < offset + 8:
        return 0
    order = '<' if cdr[1] & 1 else '>'
    sec, nanosec = struct.unpack_from(order + 'iI', cdr, offset)
    return sec * 1_000_000_000 + nanosec


def leading_stamp(cdr: bytes) -> float:
    """Return the time (s) a serialized message starts with (``leading_stamp_ns`` at 4)."""
    return leading_stamp_ns(cdr) * 1e-9


def schema_text(type_name: str) -> str:
    """Return the ros2msg schema of a message type (the full nested definitions)."""
    pkg, _, _ = _split(type_name)
    main = _msg_file(type_name).read_text()
    parts = [main.rstrip('\n')]
    seen: set[str] = set()

    def visit(text: str, package: str) -> None:
        for dep in _nested(text, package):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, _, dname = _split(dep)
            dtext = _msg_file(dep).read_text()
            parts.append(f'{SEPARATOR}\nMSG: {dpkg}/{dname}\n{dtext.rstrip(chr(10))}')
            visit(dtext, dpkg)

    visit(main, pkg)
    return '\n'.join(parts) + '\n'


def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of a message type, as rosbag2 records it."""
    pkg, sub, name = _split(type_name)
    path = share_path(pkg, sub, f'{name}.json')
    data = json.loads(path.read_text())
    full = f'{pkg}/{sub}/{name}'
    for entry in data['type_hashes']:
        if entry['type_name'] == full:
            return entry['hash_string']
    raise ValueError(f'no type hash for {full} in {path}')
