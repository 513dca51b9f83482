"""scripts/kill_agent and scripts/start_agent: act on the processes of a running mission.

``kill K`` signals agent K's process group by the PID in the run folder's ``pids.json``.
``start K`` asks the running launcher (through the run folder) to start agent K again, so the
new process stays inside the run's network namespace and under the launcher's care; ``start
recorder`` starts a recorder again after one was killed (it writes ``run.<i>.mcap``). The
launcher answers every request; a bad one is refused with its reason, and never ends the
mission. ``cut K [--for S]`` and ``restore K`` take agent K's network link down and up again
on a mission flown with ``--hosts`` (scripts/cut_link, scripts/restore_link): ``ip link set
hK down|up`` in the run's namespace, where the bridge is (swarmlift_sandbox.hosts).

Exit codes: 0 done; 1 refused by the launcher, or no answer; 2 bad input or no mission.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time

from swarmlift.exitcodes import ExitCode
from swarmlift_sandbox import hosts
from swarmlift_sandbox.runfolder import RunFolder, latest

REPLY_TIMEOUT = 10.0  # wall s; the launcher looks at requests ten times a second


def target_name(target: str, swarm_size: int | None) -> tuple[str | None, str]:
    """(process name, '') for ``K`` or ``recorder``, or (None, why not)."""
    if target == 'recorder':
        return 'recorder', ''
    try:
        k = int(target)
    except ValueError:
        return None, f'{target!r} is neither an agent index nor "recorder"'
    if swarm_size is not None and not 1 <= k <= swarm_size:
        return None, f'there is no agent {k}: this mission has agents 1..{swarm_size}'
    if k < 1:
        return None, f'there is no agent {k}: agents are numbered from 1'
    return f'agent_{k}', ''


def wait_reply(path, timeout: float = REPLY_TIMEOUT) -> dict | None:
    """Return the launcher's reply to a start request, or None after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            time.sleep(0.05)
    return None


def main(argv=None) -> int:
    """Kill, start, cut or restore an agent (or the recorder) of the running mission."""
    ap = argparse.ArgumentParser(prog='agentctl')
    ap.add_argument('action', choices=['kill', 'start', 'cut', 'restore'])
    ap.add_argument('target', help='1-based agent index (or "recorder")')
    ap.add_argument('--signal', default='KILL', choices=['KILL', 'TERM', 'INT', 'STOP', 'CONT'])
    ap.add_argument('--for', dest='seconds', type=float,
                    help='cut: restore the link after this many wall seconds')
    ap.add_argument('--run-dir', default=str(latest()),
                    help='run folder of the mission (default: runs/latest)')
    args = ap.parse_args(argv)
    prog = {'cut': 'cut_link', 'restore': 'restore_link'}.get(args.action,
                                                             f'{args.action}_agent')
    run = RunFolder(args.run_dir)
    # kill and start need the launcher running: a pids.json it could not clear (a read-only
    # disk) lists processes that have ended, whose PIDs may be another's by now
    pids = run.pids()
    env = run.env() if args.action in ('cut', 'restore') else run.running()
    if not pids or env is None:
        print(f'{prog}: error: no running mission in {run.path}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    name, why = target_name(args.target, env.get('swarm_size'))
    if name is None:
        print(f'{prog}: error: {why}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.action in ('cut', 'restore'):
        return set_link(prog, run, env, name, args)
    if args.action == 'kill':
        if name not in pids:
            print(f'{prog}: error: {name} is not running in {run.path}', file=sys.stderr)
            return ExitCode.FAILED
        sig = getattr(signal, f'SIG{args.signal}')
        try:
            run.note_kill(name, pids[name], sig)   # meant: not a kill from outside
        except OSError as exc:
            print(f'{prog}: warning: could not note the kill in {run.kills} ({exc}): the '
                  'launcher will take it for a kill from outside', file=sys.stderr)
        try:
            os.killpg(pids[name], sig)
        except ProcessLookupError:
            print(f'{prog}: error: {name} (pid {pids[name]}) has just ended', file=sys.stderr)
            return ExitCode.FAILED
        print(f'{prog}: sent SIG{args.signal} to {name} (pid {pids[name]})')
        return ExitCode.OK
    reply = wait_reply(run.request_start(name))
    if reply is None:
        print(f'{prog}: error: the launcher did not answer within {REPLY_TIMEOUT:g} s (is the '
              f'mission in {run.path} still running?)', file=sys.stderr)
        return ExitCode.FAILED
    print(f'{prog}: {reply["message"]}', file=sys.stdout if reply['ok'] else sys.stderr)
    return ExitCode.OK if reply['ok'] else ExitCode.FAILED


def set_link(prog: str, run: RunFolder, env: dict, name: str, args) -> int:
    """Take agent link ``name`` down or up on a mission flown with --hosts."""
    if not env.get('hosts'):
        print(f'{prog}: error: the mission in {run.path} does not fly on hosts of their own '
              '(run_mission --hosts): its agents have no link to cut', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if name == 'recorder':
        print(f"{prog}: error: the recorder runs on the sim's host; cut an agent's link",
              file=sys.stderr)
        return ExitCode.BAD_INPUT
    if args.seconds is not None and not (args.action == 'cut' and args.seconds > 0):
        print(f'{prog}: error: --for takes seconds > 0, with cut only', file=sys.stderr)
        return ExitCode.BAD_INPUT
    if run.running() is None:
        print(f'{prog}: error: no running mission in {run.path}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    k = int(name[len('agent_'):])

    def ip_link(up: bool) -> bool:
        res = subprocess.run(['nsenter', f'--net=/proc/{env["launcher_pid"]}/ns/net', '--', 'ip',
                              'link', 'set', hosts.link(k), 'up' if up else 'down'],
                             capture_output=True, text=True)
        if res.returncode != 0:
            print(f'{prog}: error: {res.stderr.strip()}', file=sys.stderr)
        return res.returncode == 0

    if not ip_link(args.action == 'restore'):
        return ExitCode.FAILED
    print(f"{prog}: agent {k}'s link ({hosts.link(k)}) is "
          f'{"up" if args.action == "restore" else "down"}', flush=True)
    if args.seconds is not None:
        time.sleep(args.seconds)
        if not ip_link(True):
            return ExitCode.FAILED
        print(f"{prog}: agent {k}'s link ({hosts.link(k)}) is up again after "
              f'{args.seconds:g} s')
    return ExitCode.OK


if __name__ == '__main__':
    sys.exit(main())
