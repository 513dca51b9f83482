"""Test helper: a participant without the run's key that attacks agent K while the sim flies.

    intruder.py K ROUNDS [--no-early]

From its start until sim time 2 s: commands for tick 0 on /agent_K/cmd, unsealed (to take the
topic's first-publisher lock before agent K is up). After sim time 2 s it sends ROUNDS rounds
of:
- a forged state on /agent_K/state (the current tick + 1, the agent 10 m off), unsealed;
- a genuine state of the sim, captured earlier, sent again (a replay), and the same bytes cut
  short (no AgentState at all: 'malformed' when nothing is sealed);
- a forged command on /agent_K/cmd (the current tick, a sane force), unsealed;
- a forged mission (another goal) on /mission, unsealed;
then prints what it sent as one JSON line. With authentication on, the agent must drop the
forged and the replayed states and the forged missions, and the sim the forged commands: the
run equals the in-process run of the same scenario.
"""

import json
import sys
import time

import rclpy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from payload_msgs.msg import AgentCommand, AgentState
from payload_msgs.msg import Mission as MissionMsg
from swarmlift_ros import qos
from swarmlift_sandbox.isolation import require_isolated


def main() -> None:
    require_isolated('intruder')
    k, rounds = int(sys.argv[1]), int(sys.argv[2])
    early_on = sys.argv[3:4] != ['--no-early']
    rclpy.init()
    node = rclpy.create_node('intruder')
    seen = {'t': 0.0, 'tick': 0, 'run': 0, 'raw': []}

    def on_state(data: bytes) -> None:
        from rclpy.serialization import deserialize_message
        try:
            state = deserialize_message(data, AgentState)
        except Exception:  # noqa: BLE001 - its own cut-short bytes come back to it
            return
        seen['tick'], seen['run'] = state.tick, state.seal.run
        seen['raw'] = (seen['raw'] + [data])[-5:]

    node.create_subscription(Clock, '/clock', lambda m: seen.update(
        t=m.clock.sec + m.clock.nanosec * 1e-9), qos.CLOCK)
    node.create_subscription(AgentState, f'/agent_{k}/state', on_state, qos.STATE, raw=True)
    # from the start, before agent K is up: commands for tick 0, to take the topic's lock
    # (with --no-early its writer comes later too: an unsealed lock refuses every writer while
    # it cannot tell who was first)
    pub_cmd = node.create_publisher(AgentCommand, f'/agent_{k}/cmd', qos.COMMAND) \
        if early_on else None
    early = 0
    give_up = time.monotonic() + 120.0   # a mission it never saw fly: say so, do not hang
    while seen['t'] < 2.0:
        if time.monotonic() > give_up:
            print(f'intruder: no /clock at 2 s of sim time within 120 s (last {seen["t"]})',
                  flush=True)
            sys.exit(3)
        rclpy.spin_once(node, timeout_sec=0.05)
        if early_on and seen['t'] == 0.0 and pub_cmd.get_subscription_count():
            cmd = AgentCommand(tick=0, agent_id=k)
            cmd.force.z = 40.0
            pub_cmd.publish(cmd)
            early += 1
    pub_state = node.create_publisher(AgentState, f'/agent_{k}/state', qos.STATE)
    if pub_cmd is None:
        pub_cmd = node.create_publisher(AgentCommand, f'/agent_{k}/cmd', qos.COMMAND)
    pub_mission = node.create_publisher(MissionMsg, '/mission', qos.MISSION)
    # until its writers are matched and it holds a genuine state to replay (on the hosts layout
    # the sim may fly past 2 s before this reader is matched: then it has captured nothing yet)
    end = time.monotonic() + 30.0
    while (pub_state.get_subscription_count() == 0 or pub_cmd.get_subscription_count() == 0
           or not seen['raw']) and time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    if not seen['raw']:
        raise SystemExit('intruder: no state of agent %d captured in 30 s' % k)
    sent = {'early_commands': early, 'forged_states': 0, 'replayed_states': 0,
            'garbage_states': 0, 'forged_commands': 0, 'forged_missions': 0}
    for _ in range(rounds):
        rclpy.spin_once(node, timeout_sec=0.02)
        old = seen['raw'][0]
        forged = AgentState(tick=seen['tick'] + 1, agent_id=k)
        forged.position.x = forged.position.z = 10.0
        forged.seal.run = seen['run']   # the run id is no secret (every message shows it)
        pub_state.publish(forged)
        sent['forged_states'] += 1
        pub_state.publish(old)   # genuine bytes, an old tick
        sent['replayed_states'] += 1
        pub_state.publish(old[:-9])   # bytes that are no message
        sent['garbage_states'] += 1
        cmd = AgentCommand(tick=seen['tick'], agent_id=k)
        cmd.force.z = 40.0
        cmd.seal.run = seen['run']
        pub_cmd.publish(serialize_message(cmd))
        sent['forged_commands'] += 1
        mission = MissionMsg(swarm_size=7)
        mission.goal.x = 100.0
        pub_mission.publish(mission)
        sent['forged_missions'] += 1
        end = time.monotonic() + 0.1
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.05)
    node.destroy_node()
    rclpy.try_shutdown()
    print(json.dumps(sent), flush=True)


if __name__ == '__main__':
    main()
