"""Wait for the tick path's messages without an executor.

The one module of swarmlift that touches rclpy below its public API.

rclpy's executors build a wait set, a generator of ready work and a task per message on every
``spin_once``; that machinery, not DDS, took three quarters of a lock-step tick
(the raw wait-set ping-pong of bench_lockstep). ``TickWait`` waits on a fixed list of
subscriptions with rclpy's own C-extension wait set, made once, takes a message of each ready
subscription and hands it to that subscription's handler. It also waits on rclpy's
SIGINT guard condition (as the executors do), so a signal ends the wait at once; a context that
was shut down raises ``ExternalShutdownException`` as the executors do.

What it uses below rclpy's public API (checked by tests/ros/test_waitset.py, which fails
loudly if a pinned rclpy upgrade changes any of it):
- ``rclpy.impl.implementation_singleton.rclpy_implementation.WaitSet`` (constructor with six
  entity counts and the context's handle; ``clear_entities``, ``add_subscription``,
  ``add_guard_condition``, ``wait(timeout_ns)``, ``is_ready('subscription', index)``);
- ``Subscription.handle.take_message(msg_type, raw)`` -> ``(message, info)`` or None;
- ``Context.handle``, ``GuardCondition.handle``, and ``rclpy.signals.SignalHandlerGuardCondition``.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Sequence

from rclpy.executors import ExternalShutdownException
from rclpy.guard_condition import GuardCondition
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.signals import SignalHandlerGuardCondition
from rclpy.subscription import Subscription

from swarmlift_ros.process import settle_after_signal
from swarmlift_ros.tickprofile import NoStages, StageClock

# handler(message, info): message is bytes for a raw subscription, else the typed message;
# info is rclpy's message info dict (publication_sequence_number, timestamps)
Handler = Callable[[object, dict], None]

# wall s (monotonic) after which every wait of this process wakes, whatever the wall clock
# does: Fast DDS's timed waits end at a CLOCK_REALTIME deadline (pthread_cond_timedwait), so a
# wall clock stepped back an hour would hold a wait in progress for an hour
WAKE_EVERY = 0.1


class Waker:
    """Trigger guard conditions every WAKE_EVERY s of the monotonic clock.

    From a daemon thread of its own: a wait on one of them never outlasts a step of the wall clock
    by more.

    ``add`` a guard condition to wake; ``remove`` it before it is destroyed (the trigger and
    the removal hold one lock, so no destroyed guard condition is ever triggered).
    """

    _lock = threading.Lock()
    _guards: set = set()
    _thread: threading.Thread | None = None

    @classmethod
    def add(cls, guard: GuardCondition) -> None:
        """Wake ``guard`` from now on, starting the thread on first use."""
        with cls._lock:
            cls._guards.add(guard)
            if cls._thread is None:
                cls._thread = threading.Thread(target=cls._run, name='swarmlift-waker',
                                               daemon=True)
                cls._thread.start()

    @classmethod
    def remove(cls, guard: GuardCondition) -> None:
        """Stop waking ``guard`` (before it is destroyed)."""
        with cls._lock:
            cls._guards.discard(guard)

    @classmethod
    def _run(cls) -> None:
        while True:
            time.sleep(WAKE_EVERY)   # CLOCK_MONOTONIC
            with cls._lock:
                for guard in cls._guards:
                    guard.trigger()


class TickWait:
    """Waits on ``entries`` (subscription, handler) and SIGINT, with no executor.

    ``spin_once(timeout_sec)`` has the shape of an executor's: it waits at most ``timeout_sec``
    for a message (None: for ever), then takes and handles one message of every ready
    subscription, in the order of ``entries`` (what else waits makes the next wait return at
    once; a take that finds nothing costs as much as one that finds a message); it returns
    how many it handled.
    """

    def __init__(self, context, entries: Sequence[tuple[Subscription, Handler]],
                 stages: StageClock | NoStages | None = None, batch: bool = False) -> None:
        # swarmlift_ros.tickprofile: books 'wait' and 'take'
        self._stages = NoStages() if stages is None else stages
        # batch: take every message that waits on a ready subscription and hand them on in one
        # call, oldest first, as a list of (message, info) (an agent answers the newest valid
        # one of them)
        self._batch = batch
        self._context = context
        self._entries = list(entries)
        self._sigint = SignalHandlerGuardCondition(context)
        self._wake = GuardCondition(None, None, context=context)
        Waker.add(self._wake)
        self._ws = _rclpy.WaitSet(len(self._entries), 2, 0, 0, 0, 0, context.handle)

    def spin_once(self, timeout_sec: float | None = None) -> int:
        """Wait for a message, a signal or the timeout; handle what is ready, return how many."""
        ws = self._ws
        end = None if timeout_sec is None else time.monotonic() + max(0.0, timeout_sec)
        while True:   # until a message, a signal, or ``end`` on the monotonic clock
            ws.clear_entities()
            for sub, _ in self._entries:
                with sub.handle:
                    ws.add_subscription(sub.handle)
            with self._sigint.handle:
                ws.add_guard_condition(self._sigint.handle)
            with self._wake.handle:
                ws.add_guard_condition(self._wake.handle)
            ws.wait(-1 if end is None else max(0, int((end - time.monotonic()) * 1e9)))
            if not ws.is_ready('guard_condition', 1) or ws.is_ready('guard_condition', 0) or \
                    any(ws.is_ready('subscription', i) for i in range(len(self._entries))) or \
                    end is not None and time.monotonic() >= end:
                break   # the Waker alone woke it early: wait on
        if ws.is_ready('guard_condition', 0):
            # a signal: rclpy's own thread triggered the guard and shuts the context down
            # next, maybe not yet; a node's teardown must not run beside that shutdown
            settle_after_signal(self._context)
        if not self._context.ok():
            raise ExternalShutdownException()
        stages = self._stages
        stages.mark('wait')
        handled = 0
        for i, (sub, handler) in enumerate(self._entries):
            if ws.is_ready('subscription', i):
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, sub.raw)
                    if self._batch and taken is not None:
                        batch = [taken]
                        while (taken := sub.handle.take_message(sub.msg_type, sub.raw)):
                            batch.append(taken)
                        taken = batch
                stages.mark('take')
                if taken is not None:
                    if self._batch:
                        handler(taken)
                        handled += len(taken)
                    else:
                        handler(taken[0], taken[1])
                        handled += 1
        return handled

    def poll(self) -> int:
        """Take and handle one message of every subscription that has one, without waiting.

        A take that finds nothing costs far less than a wait, even one with a zero timeout (its
        futex sleep and wake; scripts/bench_lockstep --stages prints both), so a caller that
        expects messages to be there already looks first.
        """
        stages = self._stages
        handled = 0
        for sub, handler in self._entries:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
            if taken is not None:
                stages.mark('take')
                handler(taken[0], taken[1])
                handled += 1
        stages.mark('take')
        return handled

    def destroy(self) -> None:
        """Destroy the wait set and the wake guard condition."""
        if self._wake is not None:
            Waker.remove(self._wake)
            self._wake.destroy()
            self._wake = None
        if self._sigint is not None:
            self._sigint.destroy()
            self._sigint = None
