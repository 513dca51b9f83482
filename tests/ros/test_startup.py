"""The sim's start-up: whom it waits for before tick 0 (sim_node.startup)."""

from types import SimpleNamespace

from sim_node.startup import StartupMixin
from swarmlift_ros.topics import LAUNCHER_NODE


class _Graph(StartupMixin):
    """The sim's /clock writer and the readers the graph shows on it, without ROS."""

    def __init__(self, readers: list[str], matched: int) -> None:
        self.readers = readers
        self.pub_clock = SimpleNamespace(topic_name='/clock',
                                         get_subscription_count=lambda: matched)

    def get_subscriptions_info_by_topic(self, topic: str) -> list[SimpleNamespace]:
        assert topic == '/clock'
        return [SimpleNamespace(node_name=name) for name in self.readers]


def test_the_launcher_is_ready_once_its_node_reads_the_clock_and_the_writer_matched_it():
    assert not _Graph([], 0)._launcher_ready()
    assert not _Graph(['agent'], 1)._launcher_ready()             # somebody else's reader
    assert not _Graph(['agent', LAUNCHER_NODE], 1)._launcher_ready()   # shown, not matched
    assert _Graph(['agent', LAUNCHER_NODE], 2)._launcher_ready()
