"""Find the data a package ships (scenarios, campaign specs, the Foxglove layout).

Every shipped file is installed under the package's ``share/`` folder and found through the
ament index, so it works from any install space as ``ros2 run`` users expect.
"""

from __future__ import annotations

import pathlib

from ament_index_python.packages import PackageNotFoundError, get_package_share_directory


class NotInstalled(LookupError):
    """A package whose shipped data was asked for is not in the ament index."""


def share_path(package: str, *parts: str) -> pathlib.Path:
    """Return ``share/<package>/<parts>`` of the install space that holds ``package``."""
    try:
        return pathlib.Path(get_package_share_directory(package), *parts)
    except PackageNotFoundError:
        raise NotInstalled(f'the {package} package is not in the ament index: source the '
                           'workspace (ros_ws/install/setup.bash)') from None
