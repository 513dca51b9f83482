"""Run and end a ROS process of swarmlift: its scheduling, and an end in bounded time.

Whatever hangs, a node ends within a bounded time.

Every node calls ``arm_exit_deadline`` as its shutdown begins. The launcher starts every node
under a guard (swarmlift_sandbox.guard) that SIGTERMs it when the launcher dies and SIGKILLs
it if it has not ended in time; this deadline is the node's own second line. The sim, the
agents and the recorder end with ``leave`` once their work is done, without tearing their
DDS participant down (the teardown that hung).
"""

from __future__ import annotations

import faulthandler
import logging
import os
import signal
import sys
import time
from collections.abc import Callable
from typing import NoReturn, TypeVar

from swarmlift.files import InputError, LossyStream, open_files_problem, read_yaml

T = TypeVar('T')
_stopping = False   # a SIGINT or SIGTERM came (stop_on_signals)

# the signal on which a node writes every thread's Python stack to its log (stderr), and runs on
STACKS = signal.SIGUSR2
# wall s a node process has to end once its shutdown began (arm_exit_deadline)
EXIT_DEADLINE = 5.0
# wall s at most that a node's teardown waits for rclpy's signal thread (settle_after_signal)
SIGNAL_SETTLE = 1.0


# the scheduling policies a node can run under (parameter ``scheduling``; set_scheduling)
SCHEDULING = {'normal': os.SCHED_OTHER, 'batch': os.SCHED_BATCH}


def age(pid: int | str = 'self') -> float:
    """Wall s since the process started (its fork, before any exec; 10 ms steps)."""
    with open(f'/proc/{pid}/stat') as f:
        started = int(f.read().rsplit(')', 1)[1].split()[19])   # field 22: clock ticks
    return time.clock_gettime(time.CLOCK_BOOTTIME) - started / os.sysconf('SC_CLK_TCK')


def set_scheduling(policy: str) -> int:
    """Put every thread of this process under a scheduling policy; return how many were set.

    Put every thread of this process under ``policy`` ('normal': SCHED_OTHER, 'batch':
    SCHED_BATCH, see sched(7)); threads started later inherit it from the thread that starts
    them. Returns how many threads were set. No privilege is needed for either.

    What 'batch' does to a lock-step run: the sim, the agents and their middleware threads wake
    each other every tick, and under SCHED_OTHER a woken thread preempts the one running (the
    sim, as it publishes the tick's states). The kernel does not preempt on the wakeup of a
    SCHED_BATCH thread, which then runs on a free core or at the next slice: the sim sends a
    tick's states in one go, with its caches warm (at n = 7 its involuntary context switches
    per tick fell from 12 to 2.5 in one scripts/bench_lockstep --stages run). The price:
    neither does it preempt anybody else's busy process, so on a busy machine each wakeup
    waits for a slice. Hence 'normal' is the default everywhere and 'batch' an option
    (docs/architecture.md).
    """
    try:
        code = SCHEDULING[policy]
    except KeyError:
        raise ValueError(f"scheduling must be one of {', '.join(SCHEDULING)}, got "
                         f"{policy!r}") from None
    done = 0
    for tid in os.listdir('/proc/self/task'):
        try:
            os.sched_setscheduler(int(tid), code, os.sched_param(0))
            done += 1
        except ProcessLookupError:   # a thread that ended meanwhile
            pass
    return done


def arm_exit_deadline(seconds: float = EXIT_DEADLINE) -> None:
    """Give this process ``seconds`` to exit from now, whoever its parent is.

    Also when the parent that would escalate to SIGKILL is dead.

    Called by every node as its shutdown begins. A node's shutdown can hang in C code (Fast
    DDS's ``destroy_node`` waiting on a mutex one of its threads holds), where no Python
    handler runs again; a SIGALRM whose action is the default one ends the process from the
    kernel, like a SIGKILL (exit status -14).
    """
    signal.signal(signal.SIGALRM, signal.SIG_DFL)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    # the shutdown is under way and bounded: a second Ctrl-C or SIGTERM would only break
    # into it (a KeyboardInterrupt inside destroy_node)
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, signal.SIG_IGN)


def prepare_node(name: str, args: list[str] | None) -> None:
    """Ready this process to run node ``name``: limits, parameter files, lossy logs.

    Its open-file limit and ``--params-file`` arguments checked (SystemExit(2) with one line when
    one fails), and stdout and stderr that drop what a full disk refuses, so that a log line never
    ends a node.
    """
    problem = open_files_problem()
    if problem:
        print(f'{name}: error: {problem}', file=sys.stderr)
        raise SystemExit(2)
    argv = sys.argv if args is None else args
    for flag, value in zip(argv, argv[1:], strict=False):
        if flag == '--params-file':
            try:
                read_yaml(value, 'parameter file')
            except InputError as exc:
                print(f'{name}: error: --params-file {exc}', file=sys.stderr)
                raise SystemExit(2) from None
    if not isinstance(sys.stdout, LossyStream):
        sys.stdout, sys.stderr = LossyStream(sys.stdout), LossyStream(sys.stderr)


def leave(code: int = 0) -> NoReturn:
    """End this process now with ``code``, once a node's work is done, without teardown.

    Its last messages acknowledged and its files closed: stdout, stderr and Python's logging are
    flushed, then ``os._exit``, without destroying the nodes or the context, and without atexit
    handlers or finalizers.

    Destroying a process's last node deletes its DDS participant, and Fast DDS's
    ``delete_participant`` busy-waits in ``DomainParticipantImpl::set_listener`` for as long as
    a discovery callback is in flight (eProsima/Fast-DDS#6513); at the end of a mission every
    peer leaves at once, and discovery callbacks are in flight. Seen: a SIGKILLed launcher's
    agent spinning in ``set_listener`` for 94 s; agent 5 of a by-hand rosnet mission in a CI
    run ending -14 (its exit deadline); ad hoc, 2 agents of some 60 one-second missions that
    burned a core for their whole 5 s deadline. Peers see a participant that left like this go
    when its lease ends, as after a SIGKILL, which the sim's sender locks and loss detection
    expect.
    """
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):   # closed, or a reader that is gone
            pass
    os._exit(code)


def settle_after_signal(context=None) -> None:
    """Wait, after a signal, until rclpy's signal thread has shut ``context`` down.

    After a SIGINT or SIGTERM, before anything of rclpy is destroyed: wait (SIGNAL_SETTLE s
    at most) until rclpy's signal thread has shut ``context`` (the default one: None) down.

    On a signal, rclpy's own thread walks its list of SIGINT guard conditions, triggering each,
    then shuts every context down. The main thread meanwhile raises KeyboardInterrupt or wakes
    on the first guard; if its teardown destroys an executor or a wait (their guard conditions)
    while that thread still walks the list, the thread triggers freed memory. Seen: agents
    ending with SIGSEGV after a Ctrl-C, 1 in some 100 shutdowns; the core dump's faulting
    thread was rclpy's, in ``rcl_trigger_guard_condition``. Without rclpy's handlers (a node
    initialised with SignalHandlerOptions.NO, as the recorder and the launcher's monitor are)
    there is no such thread, and nothing to wait for.
    """
    from rclpy.signals import SignalHandlerOptions, get_current_signal_handlers_options
    from rclpy.utilities import get_default_context
    if get_current_signal_handlers_options() == SignalHandlerOptions.NO:
        return
    context = get_default_context() if context is None else context
    deadline = time.monotonic() + SIGNAL_SETTLE
    while context.ok() and time.monotonic() < deadline:
        time.sleep(0.001)


N = TypeVar('N')


def run_node(name: str, args: list[str] | None, make: Callable[[], N],
             fly: Callable[[N], int], on_exit: Callable[[N], None] | None = None,
             teardown: Callable[[N], None] | None = None) -> int:
    """Run one node from its start to its end; return its exit code (swarmlift.exitcodes).

    The one skeleton of every node's entry point: refuse to start outside a private network,
    ready the process (``prepare_node``), have SIGUSR2 write the stacks, ``rclpy.init``, then
    ``fly(make())``. A SIGINT or SIGTERM ends it with 130 (ExitCode.INTERRUPTED), also when it
    lands during a publish and fails it (``overtaken_by_shutdown``). Once the node exists,
    ``on_exit(node)`` runs in every case, within the exit deadline (files closed, what it
    reports on its way out, its last acknowledgements). Only an error on its way out tears the
    node down (``teardown``) and rclpy, so that its traceback is printed; otherwise the DDS
    participant is left as it is for ``leave``.
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from swarmlift.exitcodes import ExitCode
    from swarmlift_sandbox.isolation import require_isolated
    require_isolated(name)
    prepare_node(name, args)
    dump_stacks_on_signal()
    rclpy.init(args=args)
    node = None
    code = ExitCode.OK
    try:
        node = make()
        code = fly(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        settle_after_signal(None if node is None else node.context)
        code = ExitCode.INTERRUPTED
    except Exception:
        if node is None or not overtaken_by_shutdown(node.context):
            raise
        quiet_logger(node).info('stopped by a signal during a publish')
        code = ExitCode.INTERRUPTED
    finally:
        arm_exit_deadline()
        if node is not None and on_exit is not None:
            on_exit(node)
        if sys.exc_info()[0] is not None:   # an error on its way out
            if node is not None and teardown is not None:
                teardown(node)
            rclpy.try_shutdown()
    return int(code)


class _ConsoleLogger:
    """What a node logs once its context is shut down: its console line, without /rosout."""

    def __init__(self, name: str) -> None:
        self.name = name

    def _line(self, level: str, text: str) -> None:
        print(f'[{level}] [{time.time():.9f}] [{self.name}]: {text}', file=sys.stderr,
              flush=True)

    def info(self, text: str) -> None:
        """Write an INFO line."""
        self._line('INFO', text)

    def warn(self, text: str) -> None:
        """Write a WARN line."""
        self._line('WARN', text)


def quiet_logger(node):
    """Return the node's logger, or, once its context is shut down, one to the console only.

    rcl publishes every log line to /rosout as well, and says "publisher's context is
    invalid" for each line logged after a signal shut the context down.
    """
    return node.get_logger() if node.context.ok() else _ConsoleLogger(node.get_logger().name)


def overtaken_by_shutdown(context) -> bool:
    """Return whether an error of a call under way comes of a signal.

    A SIGTERM makes rclpy's signal thread shut the context down (no KeyboardInterrupt), and a
    publish that was under way then fails with RCLError "publisher's context is invalid". A
    node's main treats that as the end it was asked for, not as a crash.
    """
    return context is not None and not context.ok()


def dump_stacks_on_signal() -> None:
    """Have STACKS (SIGUSR2) write every thread's Python stack to the log, from now on.

    The process writes them to stderr, its log, and runs on: the launcher and the chaos test
    send it to a mission that stopped moving, before they end it, so that a hang leaves its
    evidence (a stack that ends in rclpy's C calls points below Python). A crash in C code
    (SIGSEGV, SIGBUS, SIGABRT, SIGFPE, SIGILL) writes them too before the process dies.
    """
    faulthandler.register(STACKS, all_threads=True, chain=False)
    faulthandler.enable(all_threads=True)


def _stop(signum, frame):
    global _stopping
    _stopping = True
    raise KeyboardInterrupt


def stop_on_signals() -> None:
    """Have SIGINT and SIGTERM raise KeyboardInterrupt and be remembered, from now on.

    ``interruptible`` reads what was remembered.
    """
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _stop)


def interruptible(call: Callable[[], T]) -> T:
    """Return ``call()``; an error it raises after a signal came is the interrupt.

    A KeyboardInterrupt raised while pybind11 converts a message in rclpy's ``take_message``
    comes out as ``RuntimeError: Unable to convert call argument '0' to Python object``, which
    would end a Ctrl-C'd process with 1, not 130.
    """
    try:
        return call()
    except KeyboardInterrupt:
        raise
    except Exception:
        if _stopping:
            raise KeyboardInterrupt from None
        raise
