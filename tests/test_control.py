"""Control core (Eq. 5, 40-45, 56, 64-66), sensing, scenario validation, the paper's cases."""

import copy
import math
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest

from swarmlift import scenario as scn
from swarmlift.controller import (
    AgentController,
    ControlError,
    ControlParams,
    Mission,
    centre_rate,
    height_offset,
    repulsion,
    transport_field,
    transport_field_slope,
)
from swarmlift.physics_params import PhysicsParams
from swarmlift.sensing import sense
from swarmlift_ros import scenarios as shipped

PRM = ControlParams()
MISSION = Mission(goal=[15, 15, 10], azimuth=math.radians(-60), elevation=math.radians(60),
                  n=7)


def test_control_core_does_not_import_rclpy():
    code = ('import sys; import swarmlift.controller, swarmlift.scenario, swarmlift.metrics, '
            'swarmlift.inprocess; sys.exit(1 if "rclpy" in sys.modules else 0)')
    assert subprocess.run([sys.executable, '-c', code]).returncode == 0


def test_transport_field_eq_64():
    rho = np.linspace(0, 20, 2001)  # beyond ~35 m, 1 - f is below double precision
    f = transport_field(rho, 2.0)
    assert f[0] == 0.0
    assert np.all(f >= 0) and np.all(f < 1)
    assert np.all(np.diff(f) > 0)
    assert transport_field(50.0, 2.0) == pytest.approx(1.0, abs=1e-12)  # saturates at 1
    # its slope is the derivative
    for r in (0.3, 2.0, 5.0):
        h = 1e-6
        fd = (transport_field(r + h, 2.0) - transport_field(r - h, 2.0)) / (2 * h)
        assert transport_field_slope(r, 2.0) == pytest.approx(fd, rel=1e-6)


def test_height_offsets_eq_43():
    level = np.array([0.0, 0.0, 1.0])
    assert height_offset(level, 3.0, -4.0) == 0.0
    n = MISSION.normal
    np.testing.assert_allclose(n, [0.25, -math.sqrt(3) / 4, math.sqrt(3) / 2], atol=1e-12)
    # the offset puts the point on the plane through p with normal n' (Eq. 42)
    for dx, dy in [(5, 0), (0, 5), (-3, 2)]:
        dz = height_offset(n, dx, dy)
        assert np.dot(n, [dx, dy, dz]) == pytest.approx(0.0, abs=1e-12)
    # an agent 5 m along the azimuth direction sits tan(30 deg) * 5 lower
    assert height_offset(n, 5 * math.cos(-math.pi / 3), 5 * math.sin(-math.pi / 3)) == \
        pytest.approx(-5 * math.tan(math.radians(30)))


@pytest.mark.parametrize('C,L', [(0.1, 1.0), (500.0, 3.0)])
def test_repulsion_is_minus_gradient_of_eq_6_and_45(C, L):
    rng = np.random.default_rng(1)
    r = rng.normal(size=3)
    pts = rng.normal(size=(4, 3)) * 3

    def U(q):
        return np.sum(C * np.exp(-np.linalg.norm(q - pts, axis=1) / L))

    h = 1e-6
    grad = np.array([(U(r + h * e) - U(r - h * e)) / (2 * h) for e in np.eye(3)])
    np.testing.assert_allclose(repulsion(r, pts, C, L), -grad, rtol=1e-6, atol=1e-9)
    assert np.all(repulsion(r, np.zeros((0, 3)), C, L) == 0)


def test_centre_moves_toward_goal_and_stops():
    ctrl = AgentController(PRM, MISSION, 0.01)
    dists = []
    for j in range(0, 40001, 100):  # 400 s
        ctrl._advance_centre(j)
        dists.append(np.linalg.norm(MISSION.goal - ctrl.centre))
    assert np.all(np.diff(dists) <= 1e-12)
    assert dists[-1] < 1e-3
    # z responds first (Eq. 65's diag(e^-|zeta_z|, ., 1)): at 10 s, z is mostly done, x-y not
    c = AgentController(PRM, MISSION, 0.01)
    c._advance_centre(1000)
    assert c.centre[2] > 8.0 and c.centre[0] < 1.0
    assert np.all(centre_rate(MISSION.goal, MISSION.goal, PRM.C_S, PRM.L_S) == 0)


def test_u_g_at_equilibrium_is_eq_56():
    # An agent exactly at its formation place (on the tilted plane through p = goal, a cable
    # length above it), at rest, sees f_A = 0: u = u_g z = (m_P / n + m + t_n m_t) g z
    p = PhysicsParams()
    prm = ControlParams(u_g=p.u_hover, cable_length=p.cable_length)
    mission = Mission(goal=[15, 15, 10], azimuth=0.3, elevation=1.2, n=7,
                      start_centre=[15, 15, 10])
    ctrl = AgentController(prm, mission, 0.01)
    r = np.array([15.0, 15.0, 10.0 + p.cable_length])
    u = ctrl.update(0.0, r, np.zeros(3))
    np.testing.assert_allclose(u, [0, 0, (20 / 7 + 1.3 + 2 * 0.003) * 9.8], atol=1e-12)
    assert p.u_hover == pytest.approx((p.m_P / p.n + p.m + p.t_n * p.m_t) * p.g)


def test_pid_terms():
    prm = ControlParams(Kp=[2, 2, 4], Ki=[0, 0, 0.5], Kd=[0, 0, 8], k_z=2.0, u_g=0.0)
    mission = Mission(goal=[0, 0, 0], azimuth=0, elevation=math.pi / 2, n=3)
    ctrl = AgentController(prm, mission, 0.01)
    # 1 m too high, moving up at 0.5 m/s: f_z = k_z (z - (p_z + L)) = 2, d f_z/dt = 1
    u = ctrl.update(0.0, np.array([0, 0, prm.cable_length + 1.0]), np.array([0, 0, 0.5]))
    assert u[2] == pytest.approx(-4 * 2 - 8 * 1.0)
    u = ctrl.update(0.01, np.array([0, 0, prm.cable_length + 1.0]), np.zeros(3))
    assert u[2] == pytest.approx(-4 * 2 + 0.5 * (-2 * 0.01))  # the integral has one step
    # x-y: pulled toward p by Kp_xy f_xy, directed along -Delta
    u = ctrl.update(0.02, np.array([3.0, 4.0, prm.cable_length]), np.zeros(3))
    f = transport_field(5.0, prm.beta)
    np.testing.assert_allclose(u[:2], -2 * f * np.array([0.6, 0.8]), rtol=1e-12)


def test_restarted_controller_rebuilds_centre():
    a = AgentController(PRM, MISSION, 0.01)
    for j in range(3001):
        a.update(j * 0.01, np.array([0, 0, 4.5]), np.zeros(3))
    b = AgentController(PRM, MISSION, 0.01)
    b.update(30.0, np.array([0, 0, 4.5]), np.zeros(3))
    np.testing.assert_array_equal(a.centre, b.centre)
    with pytest.raises(ControlError, match='backwards'):
        b.update(29.0, np.zeros(3), np.zeros(3))


def test_sensing_model():
    r = np.array([[0, 0, 0], [5, 0, 0], [0, 6.5, 0], [20, 0, 0]], dtype=float)
    obs = np.array([[6, 0, 3], [100, 0, 0]], dtype=float)
    seen = sense(r, obs, 6.0, 7.0)
    assert [list(x) for x in seen.neighbours] == [[1], [0], [], []]
    assert [list(x) for x in seen.obstacles] == [[0], [0], [], []]


def test_sensing_matches_a_plain_numpy_rule():
    """The compiled sensing equals the rule written out in numpy (3D distance <= radius,
    never oneself), for random swarms with and without obstacles."""
    rng = np.random.default_rng(7)
    for _ in range(200):
        n, m = int(rng.integers(3, 35)), int(rng.integers(0, 4))
        r = rng.uniform(-10, 10, (n, 3))
        obs = rng.uniform(-10, 10, (m, 3))
        d = np.linalg.norm(r[:, None, :] - r[None, :, :], axis=2)
        want_nb = [np.flatnonzero(row) for row in (d <= 6.0) & ~np.eye(n, dtype=bool)]
        do = np.linalg.norm(r[:, None, :] - obs[None, :, :], axis=2).reshape(n, m)
        want_ob = [np.flatnonzero(row) for row in do <= 7.0]
        seen = sense(r, obs, 6.0, 7.0)
        assert seen.neighbours == [x.tolist() for x in want_nb]
        assert seen.obstacles == [x.tolist() for x in want_ob]


def test_state_messages_follow_changing_neighbour_sets():
    """The sim's reused AgentState messages: lists set only when they change, so a change
    (and a change back) must reach the message, with the neighbours' current states."""
    from swarmlift_ros.convert import AgentStates
    obs = np.array([[0.0, 0.0, 9.0]])
    states = AgentStates(3, obs)
    r = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]])
    v = np.array([[0.0, 0, 1], [0, 0, 2], [0, 0, 3]])
    ix = np.array
    plan = [([ix([1]), ix([0, 2]), ix([1])], [ix([]), ix([0]), ix([])]),
            ([ix([1, 2]), ix([0, 2]), ix([0, 1])], [ix([]), ix([0]), ix([0])]),
            ([ix([1]), ix([0, 2]), ix([1])], [ix([0]), ix([]), ix([])])]
    for tick, (nb, ob) in enumerate(plan):
        r = r + 0.5
        msgs = states.fill(tick, 0.01 * tick, r, v, [x.tolist() for x in nb],
                           [x.astype(int).tolist() for x in ob])
        for k, m in enumerate(msgs):
            assert m.tick == tick and m.agent_id == k + 1
            assert [x.agent_id - 1 for x in m.neighbours] == nb[k].tolist()
            assert [x.position.x for x in m.neighbours] == r[nb[k], 0].tolist()
            assert [x.velocity.z for x in m.neighbours] == v[nb[k], 2].tolist()
            assert len(m.obstacles) == len(ob[k])
            assert m.position.x == r[k, 0]


def test_bad_mission_and_gains():
    with pytest.raises(ControlError, match='n must be >= 3'):
        Mission(goal=[0, 0, 0], azimuth=0, elevation=1, n=2)
    with pytest.raises(ControlError, match='elevation'):
        Mission(goal=[0, 0, 0], azimuth=0, elevation=0.0, n=3)
    with pytest.raises(ControlError, match='Kp'):
        ControlParams(Kp=[1, -1, 1])
    with pytest.raises(ControlError, match='goal'):
        Mission(goal=[0, float('nan'), 0], azimuth=0, elevation=1, n=3)


# --- scenarios ---------------------------------------------------------------------------

def _bad(mutate):
    data = scn.read_raw(shipped.resolve('nominal'))
    data = copy.deepcopy(data)
    mutate(data)
    return scn.validate(data)


@pytest.mark.parametrize('mutate,needle', [
    (lambda d: d['physics'].update(n=2), 'physics.n: must be an integer >= 3'),
    (lambda d: d['physics'].update(m_P=-20.0), 'physics.m_P: must be > 0'),
    (lambda d: d['physics'].update(k_t=float('nan')), 'physics.k_t: must be a finite number'),
    (lambda d: d['control'].update(Kp=[1, 2]), 'control.Kp: must be a list of 3'),
    (lambda d: d['control'].update(gain=3), 'control.gain: unknown key'),
    (lambda d: d.update(extra={}), 'extra: unknown section'),
    (lambda d: d['sim'].update(physics_dt=0.0003), 'sim.physics_dt: physics dt (0.0003 s) '
                                                   'must divide the control period'),
    (lambda d: d['mission'].update(elevation_deg=120), 'mission.elevation_deg: must be in'),
    (lambda d: d['mission'].pop('goal'), 'mission.goal: missing'),
    (lambda d: d.update(failures=[{'agent': 9, 'at': 1}]), 'failures[0].agent'),
    (lambda d: d['world'].update(wind={'amplitude': 1}), 'world.wind.frequency: missing'),
    (lambda d: d['world'].update(obstacles=[[1, 2]]), 'world.obstacles[0]'),
])
def test_scenario_validation_names_field_value_and_range(mutate, needle):
    errors = _bad(mutate)
    assert any(needle in e for e in errors), errors


def test_scenario_reports_all_errors_at_once(tmp_path):
    f = tmp_path / 'bad.yaml'
    f.write_text('extends: %s\nphysics: {n: 1, m: -1}\ncontrol: {L_S: 0}\n' %
                 (shipped.shipped_dir() / 'nominal.yaml'))
    with pytest.raises(scn.ScenarioError) as exc:
        scn.load(f)
    assert len(exc.value.errors) == 3
    with pytest.raises(scn.ScenarioError, match='shipped'):
        shipped.load('no_such_scenario')


def test_a_scenario_extends_a_shipped_one_by_name(tmp_path):
    """``extends: nominal`` in a file of one's own, anywhere: the shipped scenario (a file of
    that name beside it first); a name that is neither says where it looked."""
    f = tmp_path / 'mine.yaml'
    f.write_text('extends: nominal\nname: mine\nphysics: {n: 5}\n')
    sc = shipped.load(f)
    base = shipped.load('nominal')
    assert sc.name == 'mine' and sc.physics.n == 5 and sc.physics.k_t == base.physics.k_t
    assert shipped.read_raw(f)['control'] == base.raw['control']
    (tmp_path / 'nominal.yaml').write_text(f'extends: {shipped.resolve("nominal")}\n'
                                           'physics: {n: 4}\n')
    assert shipped.load(f).physics.n == 5 and shipped.load(tmp_path / 'nominal.yaml') \
        .physics.n == 4   # the file beside it wins
    f.write_text('extends: no_such_base\n')
    with pytest.raises(scn.ScenarioError, match='extends: no_such_base: no such scenario '
                       'beside mine.yaml or among'):
        shipped.load(f)
    with pytest.raises(scn.ScenarioError, match='extends: no_such_base: no such scenario '
                       'beside mine.yaml'):
        scn.load(f)   # the core alone knows no shipped scenarios


def test_shipped_scenarios_load_with_paper_values():
    sc = shipped.load('case1_obstacle')
    assert sc.physics.n == 7 and sc.physics.k_t == 10073 and sc.substeps == 40
    np.testing.assert_array_equal(sc.obstacles, [[6, 11, 10]])
    np.testing.assert_array_equal(sc.control.Kd, [0, 0, 8])
    assert sc.control.cable_length == 4.5
    assert shipped.load('case2_wind').wind.force(50.5) == pytest.approx(
        20 * np.array([1, -1, 0]) / math.sqrt(2))
    assert shipped.load('case3_failure').failures[0].agent == 1


# --- the paper's three cases, 150 s each (in-process) -----------------------------------

def _run(job):
    from swarmlift import inprocess
    name, changes = job
    raw = scn.read_raw(shipped.resolve(name))
    for section, values in changes.items():
        raw[section] = values if section == 'failures' else {**raw.get(section, {}), **values}
    res = inprocess.run(scn.build(raw))
    return job, res.traj, res.summary


NO_LEAK = {'control': {'integral_leak_time': 0.0}}
LEAK = {'control': {'integral_leak_time': 100.0}}
PAPER = ['nominal', 'case1_obstacle', 'case2_wind', 'case3_failure']
# agent 3 rejoins at the worst time of scripts/restart_scan with the paper's PID
LATE_REJOIN = {'failures': [{'agent': 3, 'at': 20.0, 'restart_at': 42.4}]}


@pytest.fixture(scope='module')
def paper_runs():
    """The paper's cases (as shipped), the same with the integral leak of restart.yaml, and
    restarts with and without the leak."""
    jobs = [(name, {}) for name in PAPER] + [(name, LEAK) for name in PAPER] + [
        ('restart', {}), ('restart', {**LATE_REJOIN, **NO_LEAK}), ('restart', LATE_REJOIN)]
    with ProcessPoolExecutor(max_workers=2) as pool:
        out = {}
        for (name, changes), traj, summ in pool.map(_run, jobs):
            key = name if not changes else (name, repr(changes))
            out[key] = (traj, summ)
    return out


def _leak_key(name, changes=LEAK):
    return (name, repr(changes))


def _common_bands(s, pos_tol):
    assert s.final_position_error <= pos_tol
    assert abs(s.final_azimuth_deg - (-60)) <= 1.0
    assert abs(s.final_elevation_deg - 60) <= 3.0


@pytest.mark.slow
def test_nominal_meets_bands(paper_runs):
    traj, s = paper_runs['nominal']
    _common_bands(s, 0.1)
    assert s.duration == pytest.approx(150.0)
    assert 80 < s.settle_time_position < 120  # about 100 s (design.md)


@pytest.mark.slow
def test_case1_obstacle_avoided(paper_runs):
    traj, s = paper_runs['case1_obstacle']
    _common_bands(s, 0.1)
    assert s.min_obstacle_to_payload > 0.0  # never inside the payload cylinder
    assert s.min_obstacle_to_agents > 1.0
    # the swarm did swerve: the path differs from the nominal one by metres
    dev = np.linalg.norm(traj['r_P'] - paper_runs['nominal'][0]['r_P'], axis=1)
    assert dev.max() > 2.0


@pytest.mark.slow
def test_case2_gust_deviation_decays(paper_runs):
    traj, s = paper_runs['case2_wind']
    _common_bands(s, 0.1)
    nom = paper_runs['nominal'][0]
    t = traj['t']
    dev = np.linalg.norm(traj['r_P'] - nom['r_P'], axis=1)
    assert dev[t < 50].max() == 0.0             # identical before the gust
    peak = dev[(t >= 50) & (t <= 62)].max()
    print(f'case 2: peak deviation from the nominal path {peak:.3f} m')
    assert peak > 0.1                            # the gust did push the payload
    assert dev[t >= 100].max() <= 0.05           # and the swarm brought it back


@pytest.mark.slow
def test_case3_failure_survived(paper_runs):
    traj, s = paper_runs['case3_failure']
    assert s.final_position_error <= 1.5
    assert abs(s.final_azimuth_deg - (-60)) <= 2.0
    assert abs(s.final_elevation_deg - 60) <= 3.0
    assert s.agents_lost == 1
    assert traj['R'][:, 2, 2].min() > 0.0        # never flips
    t, nodes = traj['t'], traj['nodes']
    after = t >= 20.0
    # agent 1 hangs a cable length below its anchor
    assert np.all(nodes[after, 0, -1, 2] < nodes[after, 0, 0, 2] - 4.0)


@pytest.mark.slow
@pytest.mark.parametrize('name', PAPER)
def test_paper_cases_keep_their_bands_with_the_integral_leak(paper_runs, name):
    # restart.yaml's departure from the paper costs none of the paper's claims
    _, s = paper_runs[_leak_key(name)]
    if name == 'case3_failure':
        assert s.final_position_error <= 1.5
        assert abs(s.final_azimuth_deg + 60) <= 2.0 and abs(s.final_elevation_deg - 60) <= 3.0
    else:
        _common_bands(s, 0.1)


@pytest.mark.slow
def test_restart_meets_nominal_bands_with_the_leak_and_not_without(paper_runs):
    equal_share = 28.0  # N: the static tension of one cable, m_P g / n plus two elements
    for key in ('restart', _leak_key('restart', LATE_REJOIN)):
        traj, s = paper_runs[key]
        _common_bands(s, 0.1)
        assert not traj['lost'][-1].any()
        assert traj['tensions'][-1][2] > 0.7 * equal_share, key
    # the paper's PID: the split of the load is a neutral mode of the integrals; the rejoined
    # agent keeps a small share and the payload ends off the goal by more than the band
    traj, s = paper_runs[_leak_key('restart', {**LATE_REJOIN, **NO_LEAK})]
    print(f'paper PID, rejoin at 42.4 s: error {s.final_position_error:.3f} m, agent 3 '
          f'carries {traj["tensions"][-1][2]:.1f} N')
    assert traj['tensions'][-1][2] < 0.4 * equal_share
    assert s.final_position_error > 0.1


# --- the sim's command checks (pure parts of sim_node.sim_ros) ---------------------------

def test_command_checks():
    from sim_node.command_guard import command_problem
    from swarmlift_ros.wire import Command

    def cmd(tick=7, agent_id=2, force=(0.0, 0.0, 40.0)):
        return Command(0, 0, 'world', tick, agent_id, force, (0.0, 0.0, 0.0), 1, bytes(32))

    assert command_problem(cmd(), 2, 500.0, 7) is None
    assert command_problem(cmd(agent_id=3), 2, 500.0, 7)[0] == 'wrong agent id'
    assert command_problem(cmd(force=(math.nan, 0, 0)), 2, 500.0, 7)[0] == 'not finite'
    assert command_problem(cmd(force=(0, math.inf, 0)), 2, 500.0, 7)[0] == 'not finite'
    assert command_problem(cmd(force=(0, 0, 600)), 2, 500.0, 7)[0] == 'too large'
    assert command_problem(cmd(tick=6), 2, 500.0, 7)[0] == 'stale tick'
    assert command_problem(cmd(tick=6), 2, 500.0, None) is None  # real time: any tick


def test_sender_lock():
    from sim_node.command_guard import SenderLock
    lock = SenderLock()
    graph = [b'agent']
    assert lock.accept(1, lambda: graph)
    assert lock.accept(2, lambda: graph)
    graph.append(b'intruder')
    assert not lock.accept(1, lambda: graph)       # the intruder's own sequence
    assert lock.accept(3, lambda: graph)            # the agent goes on
    assert not lock.accept(3, lambda: graph)        # a repeat is not the locked writer
    assert lock.accept(6, lambda: graph)            # a gap (messages a slow reader lost)
    assert not lock.accept(2000, lambda: graph)     # but not a jump into another sequence
    # the agent is lost; its dead endpoint lingers on the graph
    lock.release(lambda: graph)
    graph.append(b'restarted')
    assert lock.accept(1, lambda: graph)            # the only new writer takes the lock
    assert lock.gid == b'restarted'
    two = SenderLock()
    assert not two.accept(1, lambda: [b'a', b'b'])  # first publisher unknown
    # ... unless the command was sealed: an unsealed writer on the topic (an intruder that
    # came first) does not keep agent K's sealed commands out
    sealed = SenderLock()
    assert sealed.accept(1, lambda: [b'a', b'b'], sealed=True)
    assert sealed.accept(2, lambda: [b'a', b'b'], sealed=True)
    assert not sealed.accept(1, lambda: [b'a', b'b'], sealed=True)  # another sequence
    lag = SenderLock()
    assert lag.accept(5, lambda: [])                 # the graph lags the first message
    assert lag.gid is None and lag.accept(6, lambda: [b'w'])
    assert lag.gid == b'w' and not lag.accept(1, lambda: [b'w', b'x'])
    # a live agent declared lost (too slow) takes its topic back
    lag.release(lambda: [b'w'])
    assert lag.accept(7, lambda: [b'w']) and lag.accept(8, lambda: [b'w'])


def test_simulate_writes_trajectories_and_plot_makes_figures(tmp_path):
    import pathlib
    root = pathlib.Path(__file__).resolve().parents[1]
    out = tmp_path / 'run.npz'
    res = subprocess.run([str(root / 'scripts' / 'simulate'), 'case1_obstacle', '--duration',
                          '3', '--out', str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert '--- run summary: case1_obstacle (in-process) ---' in res.stdout
    data = np.load(out)
    assert data['t'].shape == (31,) and data['nodes'].shape == (31, 7, 4, 3)  # 10 Hz
    res = subprocess.run([str(root / 'scripts' / 'plot'), str(out), '--out-dir',
                          str(tmp_path / 'png')], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert len(list((tmp_path / 'png').glob('*.png'))) == 5
    bad = subprocess.run([str(root / 'scripts' / 'simulate'), 'no_such'], capture_output=True,
                         text=True, timeout=300)
    assert bad.returncode == 2 and 'shipped' in bad.stderr


@pytest.mark.parametrize('bad', ['position', 'velocity', 'neighbour', 'obstacle'])
def test_controller_refuses_non_finite_inputs(bad):
    # the agent node drops such a state: the law must never turn it into a command
    ctrl = AgentController(PRM, MISSION, 0.01)
    r, v = [0.0, 0.0, 4.5], [0.0, 0.0, 0.0]
    nb, ob = [(1.0, 0.0, 4.5)], [(3.0, 0.0, 0.0)]
    {'position': r, 'velocity': v}.get(bad, [0.0])[0] = math.nan
    if bad == 'neighbour':
        nb = [(math.inf, 0.0, 4.5)]
    if bad == 'obstacle':
        ob = [(3.0, math.nan, 0.0)]
    with pytest.raises(ControlError, match='finite'):
        ctrl.update(0.0, r, v, nb, ob)
    assert np.all(np.isfinite(AgentController(PRM, MISSION, 0.01).update(
        0.0, [0.0, 0.0, 4.5], [0.0] * 3, [(1.0, 0.0, 4.5)], [(3.0, 0.0, 0.0)])))


def test_trajectory_samples_hold_the_world_and_p_of_the_same_tick():
    from swarmlift import inprocess
    sc = shipped.load('nominal')
    traj = inprocess.run(sc, duration=3.0).traj
    ticks = np.round(traj['t'] / sc.control_period).astype(int)
    assert ticks[0] == 0 and ticks[-1] == 300
    ref = AgentController(sc.control, sc.mission, sc.control_period)
    for j, p in zip(ticks, traj['p'], strict=True):
        ref._advance_centre(int(j))
        np.testing.assert_array_equal(p, ref.centre)   # p(t_j), not p(t_j - T_c)


@pytest.mark.parametrize('hold', [0.0, 0.05])
def test_a_lost_vehicle_holds_its_last_input_for_lost_hold_then_gets_none(hold):
    """The failsafe of a vehicle whose agent is lost (killed, or cut off: sim.lost_hold): its
    last input for lost_hold s of sim time, then zero; back to its agent's once it answers."""
    from swarmlift import scenario as scen
    from swarmlift.world import World
    from swarmlift_ros.scenarios import resolve
    raw = scen.read_raw(resolve('nominal'))
    raw.setdefault('sim', {})['lost_hold'] = hold
    sc = scen.build(raw)
    w = World(sc)
    last = np.tile([1.0, -2.0, 30.0], (sc.physics.n, 1))
    w.step(last)
    w.lost[2] = True
    applied = []
    for _ in range(8):
        w.step(np.zeros((sc.physics.n, 3)))
        applied.append(w.applied[2].copy())
        assert not w.applied[[0, 1, 3, 4, 5, 6]].any()   # the live ones got what was sent
    held = round(hold / sc.control_period)
    for i, a in enumerate(applied):
        np.testing.assert_array_equal(a, last[2] if i < held else 0.0)
    w.lost[2] = False
    w.step(last)
    np.testing.assert_array_equal(w.applied[2], last[2])
    assert np.isnan(w.lost_since).all()
