"""Find and load the shipped scenarios by name, through the ament index.

The files the swarmlift package installs under ``share/swarmlift/scenarios``
(swarmlift_ros.share finds them from any install), loaded by the core (swarmlift.scenario).
"""

from __future__ import annotations

import pathlib

from swarmlift.files import missing_reason
from swarmlift.scenario import Scenario, ScenarioError
from swarmlift.scenario import load as load_file
from swarmlift.scenario import read_raw as read_raw_file
from swarmlift_ros.share import NotInstalled, share_path


def shipped_dir() -> pathlib.Path:
    """Return the folder of the shipped scenarios, or raise ScenarioError."""
    try:
        return share_path('swarmlift', 'scenarios')
    except NotInstalled as exc:
        raise ScenarioError('swarmlift', [str(exc)]) from None


def shipped() -> list[str]:
    """Return the names of the shipped scenarios."""
    return sorted(p.stem for p in shipped_dir().glob('*.yaml'))


def resolve(name: str | pathlib.Path) -> pathlib.Path:
    """Return a scenario file: ``name`` itself when it is a file, else the shipped one.

    A shipped name may be given with or without ``.yaml`` (``case1_obstacle``).
    """
    p = pathlib.Path(name)
    if p.exists() and (p.is_file() or len(p.parts) > 1 or not p.is_dir()):
        return p.resolve()   # a folder or FIFO given as a path: the reader says what it is
    if p.is_symlink():   # dangling, or a loop: not a name to look up
        raise ScenarioError(str(name), [missing_reason(p, 'scenario file')])
    folder = shipped_dir()
    for cand in (folder / p.name, folder / f'{p.name}.yaml'):
        if cand.is_file():
            return cand.resolve()
    raise ScenarioError(str(name), ['no such file and no shipped scenario of that name '
                                    f'(shipped: {", ".join(shipped())})'])


def load_scenario(name: str | pathlib.Path) -> Scenario:
    """Read, merge, validate and build a scenario file or shipped scenario.

    Whose ``extends`` may name a shipped scenario: ``extends: nominal``.
    """
    return load_file(resolve(name), bases=(shipped_dir(),))


def read_scenario_raw(name: str | pathlib.Path) -> dict:
    """Return the merged, unvalidated mapping of a scenario file or shipped scenario."""
    return read_raw_file(resolve(name), bases=(shipped_dir(),))
