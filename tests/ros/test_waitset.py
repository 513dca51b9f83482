"""swarmlift_ros.waitset, the one module below rclpy's public API: that what it uses is still
there in the pinned rclpy, and that its wait takes messages, times out, and ends on SIGINT and
SIGTERM as an executor's does."""

import inspect
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.ros


def test_the_private_rclpy_api_it_uses_is_there():
    from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
    from rclpy.signals import SignalHandlerGuardCondition
    for name in ('clear_entities', 'add_subscription', 'add_guard_condition', 'wait',
                 'is_ready'):
        assert callable(getattr(_rclpy.WaitSet, name, None)), f'rclpy WaitSet lost {name}'
    assert callable(getattr(_rclpy.Subscription, 'take_message', None))
    assert issubclass(SignalHandlerGuardCondition, object)
    assert 'context' in inspect.signature(SignalHandlerGuardCondition).parameters


def _node(ctx, name):
    from swarmlift_ros import qos
    return qos.LeanNode(name, context=ctx)


def test_it_takes_every_message_in_entry_order_and_times_out(ros_context):
    from std_msgs.msg import String

    from swarmlift_ros import qos
    from swarmlift_ros.waitset import TickWait
    node = _node(ros_context, 'waitset_test')
    got = []
    subs = [node.create_subscription(String, f'/w{i}', lambda m: None, qos.STATE, raw=raw)
            for i, raw in ((0, True), (1, False))]
    pubs = [node.create_publisher(String, f'/w{i}', qos.STATE) for i in range(2)]
    wait = TickWait(ros_context, [(s, lambda m, info, s=s: got.append((s.topic_name, m, info)))
                                  for s in subs])
    try:
        deadline = time.monotonic() + 10
        while any(p.get_subscription_count() == 0 for p in pubs):
            assert time.monotonic() < deadline, 'no match'
            time.sleep(0.01)
        start = time.monotonic()
        assert wait.spin_once(0.2) == 0            # nothing sent: a timeout
        assert 0.15 < time.monotonic() - start < 2.0
        for text in ('a', 'b', 'c'):
            pubs[1].publish(String(data=text))
        pubs[0].publish(String(data='raw'))
        handled, deadline = 0, time.monotonic() + 5
        while handled < 4 and time.monotonic() < deadline:
            handled += wait.spin_once(1.0)
        assert handled == 4
        assert [t for t, _, _ in got].count('/w1') == 3
        raw = [m for t, m, _ in got if t == '/w0']
        assert len(raw) == 1 and isinstance(raw[0], bytes)     # raw: the CDR bytes
        from rclpy.serialization import deserialize_message
        assert deserialize_message(raw[0], String).data == 'raw'
        assert [m.data for t, m, _ in got if t == '/w1'] == ['a', 'b', 'c']
        seqs = [info['publication_sequence_number'] for t, _, info in got if t == '/w1']
        assert seqs == sorted(seqs) and len(set(seqs)) == 3   # what the sim's lock reads
    finally:
        wait.destroy()
        node.destroy_node()


def test_batch_hands_on_every_waiting_message_in_one_call(ros_context):
    """What an agent needs to catch up: the states that queued up, in one call, oldest first
    (it answers the newest valid one)."""
    from std_msgs.msg import String

    from swarmlift_ros import qos
    from swarmlift_ros.waitset import TickWait
    node = _node(ros_context, 'newest_test')
    got = []
    sub = node.create_subscription(String, '/newest', lambda m: None, qos.STATE)
    pub = node.create_publisher(String, '/newest', qos.STATE)
    wait = TickWait(ros_context, [(sub, lambda batch: got.append([m.data for m, _ in batch]))],
                    batch=True)
    try:
        deadline = time.monotonic() + 10
        while pub.get_subscription_count() == 0:
            assert time.monotonic() < deadline, 'no match'
            time.sleep(0.01)
        for text in ('a', 'b', 'c'):
            pub.publish(String(data=text))
        time.sleep(0.5)   # all three delivered before the one wait
        assert wait.spin_once(1.0) == 3
        assert got == [['a', 'b', 'c']]
    finally:
        wait.destroy()
        node.destroy_node()


WAITER = textwrap.dedent("""
    import sys, rclpy
    from std_msgs.msg import String
    from rclpy.executors import ExternalShutdownException
    from swarmlift_ros import qos
    from swarmlift_ros.waitset import TickWait
    rclpy.init()
    node = qos.LeanNode('waiter')
    sub = node.create_subscription(String, '/nobody', lambda m: None, qos.STATE, raw=True)
    wait = TickWait(node.context, [(sub, lambda m, i: None)])
    print('waiting', flush=True)
    try:
        wait.spin_once(None)
        print('woke without an exception', flush=True)
    except KeyboardInterrupt:
        print('KeyboardInterrupt', flush=True)
    except ExternalShutdownException:
        print('ExternalShutdownException', flush=True)
""")


@pytest.mark.parametrize('sig,expected', [(signal.SIGINT, 'KeyboardInterrupt'),
                                          (signal.SIGTERM, 'ExternalShutdownException')])
def test_a_signal_ends_a_wait_without_timeout(sig, expected):
    proc = subprocess.Popen([sys.executable, '-c', WAITER], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == 'waiting'
        time.sleep(0.5)
        start = time.monotonic()
        proc.send_signal(sig)
        out, _ = proc.communicate(timeout=10)
        assert time.monotonic() - start < 3.0
        assert out.strip() == expected   # SIGTERM: rclpy's handler shuts the context down
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_teardown_after_a_signal_waits_for_rclpys_signal_thread():
    """The agents' SIGSEGV at a Ctrl-C: rclpy's signal thread triggered a SIGINT
    guard condition the main thread had just destroyed (a core dump's faulting thread, in
    rcl_trigger_guard_condition). tests/helpers/signal_race.py makes that race 2000 times:
    straight away it crashes within a few hundred rounds; after settle_after_signal, never."""
    helper = pathlib.Path(__file__).parents[1] / 'helpers' / 'signal_race.py'
    res = subprocess.run([sys.executable, str(helper), 'settle', '2000'], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 0, (res.returncode, res.stderr[-2000:])
    assert res.stdout.strip() == '2000 rounds, context down before the teardown in 2000'


def test_a_sigterm_during_a_publish_is_a_stop_not_a_crash():
    """A SIGTERM during a publish (the sim's, after its launcher was SIGKILLed) failed it with
    RCLError "publisher's context is invalid" and a traceback in the log: rclpy's signal thread
    had shut the context down. tests/helpers/publish_race.py: handled as the nodes' mains do,
    every round is a stop; unhandled, the error escapes (so the race is made)."""
    helper = pathlib.Path(__file__).parents[1] / 'helpers' / 'publish_race.py'
    res = subprocess.run([sys.executable, str(helper), 'handled', '10'], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0 and res.stdout.strip() == '10 rounds, 10 stops', res.stderr[-2000:]
    res = subprocess.run([sys.executable, str(helper), 'unhandled', '10'], capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 1 and "publisher's context is invalid" in res.stderr, res.stderr
