# Sourced by the scripts: make sure setup has run, then the venv and the workspace are active.
# shellcheck shell=bash
SWARMLIFT_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
SWARMLIFT_QUIET_SETUP=${SWARMLIFT_QUIET_SETUP:-1}
SWARMLIFT_SETUP_QUIET=$SWARMLIFT_QUIET_SETUP "$SWARMLIFT_ROOT/scripts/setup" || exit 1
export VIRTUAL_ENV="$SWARMLIFT_ROOT/.venv"
export PATH="$VIRTUAL_ENV/bin:$PATH"
export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
# shellcheck disable=SC1091
set +u; source "$SWARMLIFT_ROOT/ros_ws/install/setup.bash"; set -u
# The workspace is built with --symlink-install: its Python packages point at the source tree,
# so an edit needs no rebuild (a new file or entry point does: scripts/setup sees it).
