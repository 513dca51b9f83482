"""What the mission tests share: waiting on a run folder, its files, its scripts, small bags."""

import json
import pathlib
import subprocess
import time

from conftest import ROOT

NOMINAL = ROOT / 'swarmlift' / 'scenarios' / 'nominal.yaml'
TRIO = ROOT / 'tests' / 'helpers' / 'trio.yaml'   # nominal with three agents
TRIO_PROCESSES = 5   # what a recorded trio mission's pids.json lists: sim, recorder, 3 agents


def wait_for(pred, timeout, what):
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, f'timed out waiting for {what}'
        time.sleep(0.1)


def read_pids(run_dir):
    try:
        return json.loads((run_dir / 'pids.json').read_text())
    except (OSError, ValueError):
        return {}


def agent_events(run_dir) -> list[tuple[int, int]]:
    """Return the sim's losses and recoveries so far, as (SimEvent kind, agent) pairs."""
    from payload_msgs.msg import SimEvent
    from swarmlift_sandbox.runfolder import RunFolder
    kinds = (SimEvent.AGENT_LOST, SimEvent.AGENT_RECOVERED)
    return [(e['kind'], e['agent']) for e in RunFolder(run_dir).read_events()
            if e['kind'] in kinds]


def sim_time_of(run_dir):
    from swarmlift_sandbox.runfolder import RunFolder
    return RunFolder(run_dir).status().get('sim_time', 0.0)


def bag_events(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [m for _, _, _, m in reader.iter_decoded_messages(topics=['/sim/events'])]


def run_script(name, *args, run_dir):
    return subprocess.run([str(ROOT / 'scripts' / name), *map(str, args), '--run-dir',
                           str(run_dir)], capture_output=True, text=True, timeout=60)


def write_bag(path, finish: bool, scenario_text: str = 'name: x\n'):
    from swarmlift_bags.bag import BagWriter
    bag = BagWriter(path, custom_data={'swarmlift.scenario': scenario_text})
    bag.add_topic('/clock', 'rosgraph_msgs/msg/Clock', [])
    for i in range(50):
        bag.write('/clock', bytes([0, 1, 0, 0]) + i.to_bytes(4, 'little') + bytes(4),
                  i * 10**7, i * 10**7)
    bag.flush()
    if finish:
        bag.finish()
    else:
        bag._file.flush()  # as a SIGKILL leaves it: no summary, no footer
        bag._file.close()


def strict_json_problems(*folders) -> list[str]:
    """Every .json and .jsonl file under ``folders`` that a strict JSON parser refuses.

    Python's json takes NaN and Infinity, which JSON does not have (a browser's JSON.parse
    refuses them): here they are errors, as there."""
    def refuse(token):
        raise ValueError(f'{token} is not JSON')
    problems = []
    for folder in folders:
        for path in sorted(pathlib.Path(folder).rglob('*.json*')):
            if path.suffix not in ('.json', '.jsonl') or path.name.startswith('.'):
                continue
            lines = path.read_text().splitlines() if path.suffix == '.jsonl' else \
                [path.read_text()]
            for i, line in enumerate(lines):
                try:
                    json.loads(line, parse_constant=refuse)
                except ValueError as exc:
                    problems.append(f'{path} (line {i + 1}): {exc}')
    return problems
