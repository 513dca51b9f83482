"""The guard of one child process: its end is bounded, whoever its parent was.

    python -m swarmlift_sandbox.guard SECONDS -- CMD [ARGS...]

swarmlift_sandbox.children starts every process of a run through a guard: a small process of the
standard library alone, so it cannot hang the way a node can (in Fast DDS's C code, where no
Python handler of the node runs again). The guard runs CMD as its child,
in a session and process group of CMD's own, with PR_SET_PDEATHSIG = SIGKILL: if the guard
dies, the kernel ends CMD. Signals for CMD go to CMD's group (children, scripts/kill_agent); the
guard forwards what is sent to it (SIGINT, SIGTERM, SIGHUP), and SIGTERM when its own parent
dies (its PDEATHSIG, SIGUSR1, set by children): from then on CMD has SECONDS to exit, then the
guard SIGKILLs it. The guard exits as CMD did (the same code, or the same signal).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys

from swarmlift_sandbox.prctl import die_with_parent

PARENT_DIED = signal.SIGUSR1      # the guard's own PDEATHSIG (children sets it)
FORWARDED = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _die_with_guard() -> None:
    die_with_parent(signal.SIGKILL)


def main(argv: list[str]) -> int:
    """Run CMD as the guarded child and exit as it did: ``guard SECONDS -- CMD [ARGS...]``."""
    if len(argv) < 3 or argv[1] != '--':
        print('usage: python -m swarmlift_sandbox.guard SECONDS -- CMD [ARGS...]',
              file=sys.stderr)
        return 2
    deadline = float(argv[0])
    child = subprocess.Popen(argv[2:], start_new_session=True, preexec_fn=_die_with_guard)
    armed = False

    def on_signal(signum, frame):
        nonlocal armed
        try:
            child.send_signal(signal.SIGTERM if signum == PARENT_DIED else signum)
        except ProcessLookupError:
            pass
        if not armed:
            armed = True
            signal.setitimer(signal.ITIMER_REAL, deadline)

    def on_deadline(signum, frame):
        try:
            child.kill()
        except ProcessLookupError:
            pass

    for sig in (*FORWARDED, PARENT_DIED):
        signal.signal(sig, on_signal)
    signal.signal(signal.SIGALRM, on_deadline)
    code = child.wait()
    if code < 0:  # end as the child did: by the same signal
        signal.setitimer(signal.ITIMER_REAL, 0)
        if -code not in (signal.SIGKILL, signal.SIGSTOP):
            signal.signal(-code, signal.SIG_DFL)
        os.kill(os.getpid(), -code)
    return 128 - code if code < 0 else code


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
