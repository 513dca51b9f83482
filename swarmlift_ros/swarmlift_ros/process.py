"""How a ROS process of swarmlift ends: within a bounded time, whatever hangs.

Every node calls ``arm_exit_deadline`` as its shutdown begins. The launcher starts every node
under a guard (swarmlift_bringup.guard) that SIGTERMs it when the launcher dies and SIGKILLs
it if it has not ended in time; this deadline is the node's own second line.
"""

from __future__ import annotations

import faulthandler
import signal
from collections.abc import Callable
from typing import TypeVar

T = TypeVar('T')
_stopping = False   # a SIGINT or SIGTERM came (stop_on_signals)

# the signal on which a node writes every thread's Python stack to its log (stderr), and runs on
STACKS = signal.SIGUSR2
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
    # the shutdown is under way and bounded: a second Ctrl-C or SIGTERM would only break
    # into it (a KeyboardInterrupt inside destroy_node)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def dump_stacks_on_signal() -> None:
    """From now on STACKS (SIGUSR2) makes this process write the Python stack of every thread
    to stderr, its log, and run on: the launcher and the chaos test send it to a mission that
    stopped moving, before they end it, so that a hang leaves its evidence (a stack that ends
    in rclpy's C calls points below Python)."""
    faulthandler.register(STACKS, all_threads=True, chain=False)


def _stop(signum, frame):
    global _stopping
    _stopping = True
    raise KeyboardInterrupt


def stop_on_signals() -> None:
    """From now on SIGINT and SIGTERM raise KeyboardInterrupt and are remembered
    (``interruptible``)."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)


def interruptible(call: Callable[[], T]) -> T:
    """``call()``; an exception it raises after a SIGINT or SIGTERM came is the
    KeyboardInterrupt it stands for. A KeyboardInterrupt raised while pybind11 converts a
    message in rclpy's ``take_message`` comes out as ``RuntimeError: Unable to convert call
    argument '0' to Python object`` (seen: a launcher Ctrl-C'd in the chaos test exited 1 with
    that traceback, not 130)."""
    try:
        return call()
    except KeyboardInterrupt:
        raise
    except Exception:
        if _stopping:
            raise KeyboardInterrupt from None
        raise
