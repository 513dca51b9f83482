"""The sim's start-up: whom it waits for before tick 0 (sim_node.startup)."""

from types import SimpleNamespace

from sim_node.startup import Startup
from swarmlift_ros.topics import LAUNCHER_NODE


def _startup(readers: list[str], matched: int) -> Startup:
    """The sim's /clock writer and the readers the graph shows on it, without ROS."""
    def info(topic: str) -> list[SimpleNamespace]:
        assert topic == '/clock'
        return [SimpleNamespace(node_name=name) for name in readers]
    node = SimpleNamespace(get_subscriptions_info_by_topic=info)
    clock = SimpleNamespace(topic_name='/clock', get_subscription_count=lambda: matched)
    return Startup(node, None, SimpleNamespace(clock=clock), None, None, [], None, None, None)


def test_the_launcher_is_ready_once_its_node_reads_the_clock_and_the_writer_matched_it():
    assert not _startup([], 0)._launcher_ready()
    assert not _startup(['agent'], 1)._launcher_ready()             # somebody else's reader
    assert not _startup(['agent', LAUNCHER_NODE], 1)._launcher_ready()   # shown, not matched
    assert _startup(['agent', LAUNCHER_NODE], 2)._launcher_ready()
