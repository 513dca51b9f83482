"""Rewrite the wheel build machine's paths in the ROS wheels' exported CMake files.

The ros-jazzy-* wheels export CMake targets that name the include directories of the machine
that built them (/opt/python/cp311-cp311/...). colcon builds of interface packages that
depend on other message packages fail on those paths; this points them at this interpreter's
include directory and numpy's. Idempotent: a file is written only when it still holds a path.
"""

import pathlib
import sys
import sysconfig

import numpy


def main(venv: str) -> int:
    vers = f'{sys.version_info.major}{sys.version_info.minor}'
    dot = f'{sys.version_info.major}.{sys.version_info.minor}'
    build_root = f'/opt/python/cp{vers}-cp{vers}'
    replacements = {
        f'{build_root}/lib/python{dot}/site-packages/numpy/_core/include': numpy.get_include(),
        f'{build_root}/include/python{dot}': sysconfig.get_paths()['include'],
    }
    fixed = 0
    for path in pathlib.Path(venv, 'share').glob('*/cmake/*.cmake'):
        text = path.read_text()
        new = text
        for old, repl in replacements.items():
            new = new.replace(old, repl)
        if new != text:
            path.write_text(new)
            fixed += 1
    if fixed:
        print(f'setup: fixed wheel CMake paths in {fixed} files')
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1]))
