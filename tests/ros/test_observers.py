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


def sim(payload: int, markers: int, transform: int) -> SimpleNamespace:
    """Return a sim at tick 0 with these listener counts and every rate each tick."""
    view = SimpleNamespace(r_P=np.zeros(3), v_P=np.zeros(3), R=np.eye(3), w=np.zeros(3),
                           s=np.zeros((2, 3)), R_v=None, thrust=None)
    world = SimpleNamespace(
        tick=0, t=0.0, view=view, x=None, lost=np.zeros(2, bool), tensions=np.zeros((2, 1)),
        applied=np.zeros((2, 3)), model=SimpleNamespace(node_positions=lambda x: None),
        thrust_forces=lambda: None)
    s = SimpleNamespace(world=world, clock_every=1, listeners_every=1, _listeners=None,
                        payload_every=1, marker_every=1, diag_every=1,
                        sc=SimpleNamespace(mission=None), centres=None,
                        scene=SimpleNamespace(frame=lambda *a: 'scene'),
                        pub_clock=Pub(1), pub_payload=Pub(payload), pub_markers=Pub(markers),
                        pub_transform=Pub(transform), _publish_diagnostics=lambda: None)
    return s


@pytest.mark.parametrize('payload,markers,transform', [
    (0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1), (1, 1, 1)])
def test_each_observer_topic_goes_out_only_to_its_own_listeners(
        monkeypatch, payload, markers, transform):
    monkeypatch.setattr(observers.wire, 'encode_payload_state', lambda *a: 'state')
    monkeypatch.setattr(observers.convert, 'payload_transform', lambda *a: 'tf')
    s = sim(payload, markers, transform)
    observers.ObserversMixin._publish_world(s)
    assert len(s.pub_clock.sent) == 1
    assert s.pub_payload.sent == ['state'] * payload
    assert s.pub_markers.sent == ['scene'] * markers
    assert s.pub_transform.sent == ['tf'] * transform
