"""scripts/kill_agent and scripts/start_agent: act on the agents of a running mission.

``kill K`` signals agent K's process group by the PID in the run folder's ``pids.json``.
``start K`` asks the running launcher (through the run folder) to start agent K again, so the
new process stays inside the run's network namespace and under the launcher's care.
"""

import argparse
import json
import os
import pathlib
import signal
import sys
import time

from swarmlift.launcher import RUNS


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog='agentctl')
    ap.add_argument('action', choices=['kill', 'start'])
    ap.add_argument('agent', type=int, help='1-based agent index')
    ap.add_argument('--signal', default='KILL', choices=['KILL', 'TERM', 'INT'])
    ap.add_argument('--run-dir', default=str(RUNS / 'latest'))
    args = ap.parse_args(argv)
    run = pathlib.Path(args.run_dir)
    try:
        pids = json.loads((run / 'pids.json').read_text())
    except (OSError, ValueError):
        print(f'{args.action}_agent: error: no running mission in {run} (no pids.json)',
              file=sys.stderr)
        return 2
    name = f'agent_{args.agent}'
    if args.action == 'kill':
        if name not in pids:
            print(f'kill_agent: error: {name} is not running in {run}', file=sys.stderr)
            return 1
        os.killpg(pids[name], getattr(signal, f'SIG{args.signal}'))
        print(f'kill_agent: sent SIG{args.signal} to {name} (pid {pids[name]})')
        return 0
    if not pids:
        print(f'start_agent: error: the mission in {run} is not running', file=sys.stderr)
        return 1
    (run / 'requests' / f'start_{args.agent}').touch()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        now = json.loads((run / 'pids.json').read_text())
        if now.get(name) not in (None, pids.get(name)):
            print(f'start_agent: {name} started (pid {now[name]})')
            return 0
        time.sleep(0.1)
    print(f'start_agent: error: the launcher did not start {name} within 10 s',
          file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
