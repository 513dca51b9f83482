"""How a ROS process of swarmlift ends: within a bounded time, whatever hangs.

Every node calls ``arm_exit_deadline`` as its shutdown begins (the launcher starts its children
with PR_SET_PDEATHSIG, so they get SIGTERM when it dies, and begin their shutdown then).
"""

from __future__ import annotations

import signal

# wall s a node process has to end once its shutdown began (arm_exit_deadline)
EXIT_DEADLINE = 5.0


def arm_exit_deadline(seconds: float = EXIT_DEADLINE) -> None:
    """From now on this process has ``seconds`` to exit, whoever its parent is (also when
    the parent that would escalate to SIGKILL is dead).

    Called by every node as its shutdown begins. A node's shutdown can hang in C code (seen:
    Fast DDS's ``set_listener`` in ``destroy_node`` waiting on a mutex held by one of its
    threads, after the SIGTERM of a dead parent), where no Python handler ever runs again; a
    SIGALRM whose action is the default one ends the process from the kernel, like a SIGKILL
    (exit status -14)."""
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, seconds)
