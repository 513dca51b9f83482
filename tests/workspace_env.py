"""The environment of this process without the developer workspace (one home for the
installed-workspace test and the benchmark's other-checkout runs)."""

import os
import pathlib

WORKSPACE_VARS = ('PYTHONPATH', 'AMENT_PREFIX_PATH', 'CMAKE_PREFIX_PATH', 'VIRTUAL_ENV')


def without_workspace(root: pathlib.Path, venv: pathlib.Path,
                      other_venv: pathlib.Path | None = None) -> dict:
    """os.environ less the workspace variables and every path part inside the source tree
    ``root`` (but those inside ``venv``, which may live in it, as .venv does); with
    ``other_venv``, the parts in ``venv`` point there instead."""
    venv_s = str(venv)
    env = {}
    for key, value in os.environ.items():
        if key in WORKSPACE_VARS or key.startswith('COLCON'):
            continue
        kept = [part for part in value.split(os.pathsep)
                if venv_s in part or str(root) not in part]
        if other_venv is not None:
            kept = [part.replace(venv_s, str(other_venv)) for part in kept]
        if kept:
            env[key] = os.pathsep.join(kept)
    return env
