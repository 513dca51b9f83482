"""The nodes over real topics: a message round trip, states that follow the neighbour sets, an
agent taking the mission and the clock between ticks, and a flood of foreign missions."""

import pathlib
import sys
import time

import numpy as np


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


HELPERS = pathlib.Path(__file__).parents[1] / 'helpers'


def test_message_round_trip_between_processes(procs, ros_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from payload_msgs.msg import AgentCommand, AgentState, NeighbourState
    from swarmlift_ros import qos

    child = procs.start('echo', [sys.executable, str(HELPERS / 'echo_agent.py')])
    node = rclpy.create_node('tester', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    got = []
    node.create_subscription(AgentCommand, '/agent_1/cmd', got.append, qos.COMMAND)
    pub = node.create_publisher(AgentState, '/agent_1/state', qos.STATE)
    deadline = time.monotonic() + 20
    while pub.get_subscription_count() == 0 or node.count_publishers('/agent_1/cmd') == 0:
        assert time.monotonic() < deadline, 'echo process never appeared on the graph'
        assert child.alive(), 'echo process died'
        ex.spin_once(timeout_sec=0.05)
    for tick in range(1, 6):
        msg = AgentState(tick=tick, agent_id=1)
        msg.position.x, msg.position.y, msg.position.z = 1.0 * tick, -2.0, 0.5
        msg.neighbours = [NeighbourState(agent_id=2), NeighbourState(agent_id=3)]
        pub.publish(msg)
        deadline = time.monotonic() + 10
        while len(got) < tick:
            assert time.monotonic() < deadline, f'no answer to tick {tick}'
            ex.spin_once(timeout_sec=0.05)
        ans = got[-1]
        assert (ans.tick, ans.agent_id) == (tick, 1)
        assert (ans.force.x, ans.force.y, ans.force.z) == (2.0 * tick, -4.0, 3.0)
    ex.shutdown()
    node.destroy_node()
    procs.stop('echo')
    assert not child.alive()


def test_a_flood_of_missions_not_of_the_run_does_not_keep_the_sims_from_an_agent(ros_context,
                                                                                 tmp_path):
    """Missions not sealed with the run's key (an intruder's, a replayed bag's) that come after
    the sim's and before the agent takes it would push the sim's out of a reader of depth 1 for
    good, and the agent would fly without it. The reader keeps more, and after a flood larger
    than that the agent makes it anew and gets every writer's latched mission again."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.serialization import serialize_message

    from agent_node import agent_ros
    from payload_msgs.msg import Mission as MissionMsg
    from swarmlift_ros import convert, qos
    from swarmlift_ros.scenarios import load_scenario
    from swarmlift_sandbox import auth

    key = auth.write_secret(tmp_path / 'auth.key')
    mission = convert.mission_msg(load_scenario('nominal').mission)
    mission.seal.run = 7
    sim = rclpy.create_node('sim', context=ros_context)
    intruder = rclpy.create_node('intruder', context=ros_context)
    genuine = sim.create_publisher(MissionMsg, '/mission', qos.MISSION)
    forged = intruder.create_publisher(MissionMsg, '/mission', qos.MISSION)
    genuine.publish(auth.Sealer(auth.read_secret(key)).seal('/mission',
                                                             serialize_message(mission)))
    agent = agent_ros.AgentNode(context=ros_context, namespace='agent_2', parameter_overrides=[
        Parameter('u_g', value=40.0),
        Parameter('agent_id', value=2), Parameter('auth_key_file', value=str(key))])
    ex = SingleThreadedExecutor(context=ros_context)
    for node in (agent, sim, intruder):
        ex.add_node(node)
    try:   # the nodes go in any case: their latched missions would reach the next test
        _flood_then_retake(ex, agent, genuine, forged, mission)
    finally:
        ex.shutdown()
        for node in (agent, sim, intruder):
            node.destroy_node()


def _flood_then_retake(ex, agent, genuine, forged, mission):
    from agent_node import agent_ros
    from swarmlift_ros import qos

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.02)

    spin(10, lambda: genuine.get_subscription_count() and forged.get_subscription_count())
    spin(0.5)   # the sim's latched mission is in the agent's reader, not taken
    for _ in range(3 * qos.MISSION_READER_DEPTH):   # more than the reader keeps
        forged.publish(mission)   # unsealed
    spin(0.5)
    assert agent.poll() >= qos.MISSION_READER_DEPTH
    assert agent.controller is None, "the flood did not push the sim's mission out"
    assert agent.rejected_by_reason == {'unauthenticated': qos.MISSION_READER_DEPTH}
    deadline = time.monotonic() + 10
    while agent.controller is None and time.monotonic() < deadline:   # agent_ros.main's loop
        spin(agent_ros.POLL_WAIT)
        agent.poll()
        agent.retake_mission()
    assert agent.controller is not None and agent.run == 7
    spin(0.5)
    agent.poll()   # once retaken, only the intruder's latched one more is dropped
    assert agent.rejected_by_reason == {'unauthenticated': qos.MISSION_READER_DEPTH + 1}


def test_agent_takes_mission_and_clock_between_ticks(ros_context):
    """The agent's /mission and /clock are in a group no executor runs (its wait set holds the
    state subscription alone); the agent takes them itself: before the first state and
    every POLL_EVERY ticks."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rosgraph_msgs.msg import Clock

    from agent_node.agent_ros import POLL_EVERY, AgentNode
    from payload_msgs.msg import AgentCommand, AgentState
    from payload_msgs.msg import Mission as MissionMsg
    from swarmlift_ros import convert, qos
    from swarmlift_ros.scenarios import load_scenario

    agent = AgentNode(context=ros_context, namespace='agent_1',
                      parameter_overrides=[Parameter('use_sim_time', value=True),
                                           Parameter('u_g', value=40.0)])
    tester = rclpy.create_node('tester', context=ros_context)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(agent)
    ex.add_node(tester)
    got = []
    tester.create_subscription(AgentCommand, '/agent_1/cmd', got.append, qos.COMMAND)
    pub_state = tester.create_publisher(AgentState, '/agent_1/state', qos.STATE)
    pub_clock = tester.create_publisher(Clock, '/clock', qos.CLOCK)
    pub_mission = tester.create_publisher(MissionMsg, '/mission', qos.MISSION)

    def spin(seconds, until=lambda: False):
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            ex.spin_once(timeout_sec=0.02)

    spin(10, lambda: min(p.get_subscription_count() for p in (pub_state, pub_clock,
                                                              pub_mission)) > 0)
    pub_mission.publish(convert.mission_msg(load_scenario('nominal').mission))
    pub_clock.publish(Clock(clock=convert.to_time(12.5)))
    spin(1.0)
    assert agent.controller is None, 'an executor ran a polled subscription'
    assert agent.get_clock().now().nanoseconds == 0
    assert agent.poll() == 2
    assert agent.controller is not None
    assert agent.get_clock().now().nanoseconds == 12_500_000_000

    pub_clock.publish(Clock(clock=convert.to_time(20.0)))
    spin(0.5)
    for tick in (POLL_EVERY + 1, 2 * POLL_EVERY):  # the clock is taken on the second one
        msg = AgentState(tick=tick, agent_id=1)
        msg.header.stamp = convert.to_time(0.01 * tick)
        msg.position.z = 4.5
        pub_state.publish(msg)
        spin(5, lambda tick=tick: got and got[-1].tick == tick)
        assert got and got[-1].tick == tick, f'no answer to tick {tick}'
        want = 12.5 if tick % POLL_EVERY else 20.0
        assert agent.get_clock().now().nanoseconds == int(want * 1e9)
    # the sim's resend of the state it waits for (its answer may have been lost): the same
    # answer again, byte for byte; other bytes with that tick are a replay, never answered
    first = got[-1]
    pub_state.publish(msg)
    spin(5, lambda: len(got) > 2)
    assert len(got) == 3 and got[-1] == first and agent.rejected == 0
    msg.position.z = 9.0
    pub_state.publish(msg)
    spin(1.0)
    assert len(got) == 3 and agent.rejected_by_reason == {'replayed': 1}
    ex.shutdown()
    agent.destroy_node()
    tester.destroy_node()
