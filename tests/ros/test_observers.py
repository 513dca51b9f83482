"""The sim's observer topics (sim_node.observers): each is built and sent only when someone
takes it, at its own rate, whatever the other topics' listeners."""

from types import SimpleNamespace

import numpy as np
import pytest

from sim_node import observers


class Pub:
    """A publisher stand-in: a listener count, and what it was given."""

    def __init__(self, listeners: int) -> None:
        self.listeners, self.sent = listeners, []

    def get_subscription_count(self) -> int:
        return self.listeners

    def publish(self, msg) -> None:
        self.sent.append(msg)


def sim(payload: int, markers: int, transform: int) -> observers.Observers:
    """Return the observers of a world at tick 0 with these listener counts, every rate 1."""
    view = SimpleNamespace(r_P=np.zeros(3), v_P=np.zeros(3), R=np.eye(3), w=np.zeros(3),
                           s=np.zeros((2, 3)), R_v=None, thrust=None)
    world = SimpleNamespace(
        tick=0, t=0.0, n=2, view=view, x=None, lost=np.zeros(2, bool),
        tensions=np.zeros((2, 1)), applied=np.zeros((2, 3)),
        engine=SimpleNamespace(node_positions=lambda x: None), thrust_forces=lambda: None)
    listeners = {'/payload/state': payload, '/swarm/markers': markers,
                 '/payload/transform': transform}
    node = SimpleNamespace(get_logger=lambda: None,
                           create_publisher=lambda kind, topic, qos: Pub(listeners.get(topic, 1)))
    sc = SimpleNamespace(mission=SimpleNamespace(goal=np.zeros(3)), every=lambda rate: 1)
    cfg = SimpleNamespace(marker_rate=1.0, clock_rate=1.0, payload_rate=1.0,
                          diagnostics_rate=1.0, run_dir=None)
    obs = observers.Observers(node, sc, cfg, world, SimpleNamespace(frame=lambda *a: 'scene'))
    obs._publish_diagnostics = lambda rejected: None
    return obs


@pytest.mark.parametrize('payload,markers,transform', [
    (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)])
def test_each_observer_topic_goes_out_only_to_its_own_listeners(
        monkeypatch, payload, markers, transform):
    monkeypatch.setattr(observers.wire, 'encode_payload_state', lambda *a: 'state')
    monkeypatch.setattr(observers.convert, 'payload_transform', lambda *a: 'tf')
    s = sim(payload, markers, transform)
    s.publish_world(np.zeros((2, 3)), 0)
    assert len(s.clock.sent) == 1
    assert s.payload.sent == ['state'] * payload
    assert s.markers.sent == ['scene'] * markers
    assert s.transform.sent == ['tf'] * transform
