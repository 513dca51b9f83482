"""The ground: compliant contact with friction for the payload, the cable elements and agents."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from swarmlift.physics import Model, Stepper
from swarmlift.physics_params import GroundParams, PhysicsError, PhysicsParams

DISC = PhysicsParams(inertia=[126.67, 126.67, 250.0])   # the delivery's payload: r 5 m, l 1 m
SHAPE = (5.0, 1.0)
ZERO = np.zeros((7, 3))


def model(**ground) -> Model:
    return Model(DISC, ground=GroundParams(**ground), shape=SHAPE)


def weights(p: PhysicsParams) -> np.ndarray:
    return np.array([p.m_P, p.n * p.t_n * p.m_t, p.n * p.m]) * p.g


def test_a_landed_swarm_stays_at_rest_and_the_ground_carries_every_weight():
    m = model()
    x = m.landed_state((3.0, -2.0))
    x0 = x.copy()
    stepper = Stepper(m)
    stepper.advance(x, ZERO, periods=1000)   # 10 s
    assert np.abs(x - x0).max() < 1e-9
    np.testing.assert_allclose(stepper.last_contact, weights(DISC), rtol=1e-9)
    assert np.all(m.tensions(x) == 0.0)   # the cables lie slack
    # it rests at the stated depths: g / frequency^2, the payload on its 16 rim points 1/16 of it
    st = m.layout.view(x)
    sink = DISC.g / 60.0 ** 2
    assert st.r_P[2] == pytest.approx(0.5 - sink / 16, abs=1e-12)
    assert np.allclose(st.r_a[:, 2], -sink) and np.allclose(st.s[..., 2], -sink)


def test_a_dropped_payload_loses_energy_never_gains_it_and_comes_to_rest_on_the_ground():
    m = model()
    x = m.landed_state()
    st = m.layout.view(x)
    st.r_P[2] += 1.0   # a 1 m drop: 4.4 m/s at the ground
    st.R[:] = Rotation.from_euler('xy', [8.0, -5.0], degrees=True).as_matrix()
    stepper = Stepper(m)
    e0 = m.energy(x)
    energy, deepest = [], 0.0
    rim = m.constants.rim
    for _ in range(500):   # 5 s
        stepper.advance(x, ZERO)
        energy.append(m.energy(x))
        deepest = max(deepest, float(-(st.r_P[2] + (rim @ st.R.T)[:, 2]).min()))
    energy = np.array(energy)
    assert energy.max() <= e0 + 1e-9 * abs(e0)
    # sampled between steps, the semi-implicit Euler's energy ripples by about dt w / 2 of what
    # the contact springs hold (1.5 J at the impact); it never climbs above its past lows by more
    rise = energy - np.minimum.accumulate(energy)
    assert rise.max() < 0.005 * e0, rise.max()
    assert energy[-1] < e0 - 0.9 * DISC.m_P * DISC.g   # the drop's energy is gone
    # the stated depth: 4 cm for the 1 m drop on a corner; at rest, level on its rim
    assert deepest < 0.04
    assert np.linalg.norm(st.v_P) < 1e-3 and np.linalg.norm(st.w) < 1e-3
    assert math.degrees(math.acos(st.R[2, 2])) < 0.1
    np.testing.assert_allclose(stepper.last_contact[0], DISC.m_P * DISC.g, rtol=1e-3)


def test_friction_stops_a_sliding_payload_as_coulomb_says():
    m = model(friction=0.5)
    x = m.landed_state()
    st = m.layout.view(x)
    st.v_P[:] = [1.0, 0.0, 0.0]
    x0 = st.r_P.copy()
    stepper = Stepper(m)
    speeds = []
    for _ in range(100):
        stepper.advance(x, ZERO)
        speeds.append(np.linalg.norm(st.v_P))
    sliding = np.array(speeds) > 0.01
    assert np.all(np.diff(speeds)[sliding[1:]] < 0)   # friction never pushes it on
    assert speeds[-1] < 0.01   # stopped: what is left is its rocking on the rim, mm/s
    slid = st.r_P[0] - x0[0]
    assert slid == pytest.approx(1.0 / (2 * 0.5 * DISC.g), rel=0.1)   # v^2 / (2 mu g)


def test_without_contact_the_ground_changes_nothing():
    free = Model(DISC, shape=SHAPE)
    far = Model(DISC, ground=GroundParams(height=-1000.0), shape=SHAPE)
    xs = [mdl.hover_state([0.0, 0.0, 5.0]) for mdl in (free, far)]
    u = free.hover_input() * 1.01
    for mdl, x in zip((free, far), xs, strict=True):
        Stepper(mdl).advance(x, u, periods=200)
    assert np.array_equal(xs[0], xs[1])


def test_bad_grounds_and_steps_are_refused():
    with pytest.raises(PhysicsError, match='frequency'):
        GroundParams(frequency=0.0)
    with pytest.raises(PhysicsError, match='rim_points'):
        GroundParams(rim_points=2)
    with pytest.raises(PhysicsError, match='too long'):
        Stepper(model(frequency=5000.0))
    with pytest.raises(PhysicsError, match='needs a ground'):
        Model(DISC).landed_state()
    with pytest.raises(PhysicsError, match='beyond'):
        model().landed_state(clearance=5.0)
