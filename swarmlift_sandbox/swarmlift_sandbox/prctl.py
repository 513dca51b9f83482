"""Tie processes together with prctl(2): who dies with its parent, and who reaps orphans.

Standard library only: the guard (swarmlift_sandbox.guard) imports it.
"""

import ctypes

PR_SET_PDEATHSIG = 1
PR_SET_CHILD_SUBREAPER = 36
_libc = ctypes.CDLL(None, use_errno=True)


def die_with_parent(signum: int) -> None:
    """Have the kernel send ``signum`` to this process when its parent thread dies."""
    _libc.prctl(PR_SET_PDEATHSIG, int(signum), 0, 0, 0)


def become_subreaper() -> None:
    """Adopt the orphans of every descendant, so that they stay findable and are reaped here."""
    _libc.prctl(PR_SET_CHILD_SUBREAPER, 1, 0, 0, 0)
