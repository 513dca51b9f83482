"""Find the data a package ships (scenarios, campaign specs, message definitions, layouts).

Every shipped file is installed under the package's ``share/`` folder of an install prefix. It is
found through the ament index (a sourced workspace or a ROS install, as ``ros2 run`` users
expect), else in the prefix the package itself was installed into: a ``pip install`` of the core
and the Python API into a venv of one's own puts the same ``share/`` beside its
``lib/pythonX.Y/site-packages``, without ROS.
"""

from __future__ import annotations

import importlib.util
import pathlib


class NotInstalled(LookupError):
    """A package whose shipped data was asked for is in no install prefix that can be found."""


def share_path(package: str, *parts: str) -> pathlib.Path:
    """Return ``share/<package>/<parts>`` of the install prefix that holds ``package``."""
    try:
        from ament_index_python.packages import (
            PackageNotFoundError,
            get_package_share_directory,
        )
    except ImportError:   # no ROS in this environment: the package's own prefix
        pass
    else:
        try:
            return pathlib.Path(get_package_share_directory(package), *parts)
        except PackageNotFoundError:
            pass
    own = _own_prefix_share(package)
    if own is None:
        raise NotInstalled(f'the {package} package is not installed: source the workspace '
                           '(ros_ws/install/setup.bash), or pip install it (docs/python-api.md)')
    return pathlib.Path(own, *parts)


def _own_prefix_share(package: str) -> pathlib.Path | None:
    """Return ``<prefix>/share/<package>`` of the prefix the importable package is in, or None.

    A package installed into a prefix lives in ``<prefix>/lib/pythonX.Y/site-packages``.
    """
    try:
        spec = importlib.util.find_spec(package)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.submodule_search_locations:
        return None
    site = pathlib.Path(next(iter(spec.submodule_search_locations))).parent
    if site.name not in ('site-packages', 'dist-packages') or len(site.parents) < 3:
        return None
    share = site.parents[2] / 'share' / package
    return share if share.is_dir() else None
