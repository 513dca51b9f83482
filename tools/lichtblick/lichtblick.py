"""Open a swarmlift bag or a live mission in Lichtblick, in headless Chromium, and judge it.

A developer's tool, not part of setup or CI (the source comes from GitHub, which they cannot
reach): scripts/lichtblick --help. Given a checkout of Lichtblick's source it

- builds the web app once, with our patch set applied to a copy, and caches it (webapp.py);
- serves the app, the bag and the layout on 127.0.0.1 by byte ranges, with CORS
  (rangeserver.py);
- opens them in headless Chromium through Playwright (browse.py, in a virtual environment of
  its own), seeking to the chosen sim times, or against a mission it starts with --foxglove;
- writes a screenshot of the layout and of each panel, and report.json: the console's errors
  and warnings, whether each panel has data, and each plot's sim-time range;
- exits 1 when a panel shows nothing, a plot does not cover the bag, or the console reports a
  problem with our layout or our messages (judge.py).

Everything runs in a loopback-only network namespace of its own (swarmlift_sandbox.isolation):
Chromium's own calls home go nowhere, and a live mission's ROS processes stay in it too.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import socket
import subprocess
import sys
import time
import urllib.parse

from judge import COVER_SLACK, bag_facts, judge_shot, panel_kinds
from rangeserver import free_port, serve
from webapp import CACHE, HERE, ToolError, build, chromium, tool_python

from swarmlift.files import json_text
from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import ChildProcesses

ROOT = HERE.parent.parent
LAYOUT = ROOT / 'swarmlift_viewer' / 'foxglove' / 'swarmlift_layout.json'
LIVE_WAIT = 3.0     # wall s a live shot waits once the mission reached its sim time
LIVE_SPAN = 5.0     # s: a live plot shows at least the last LIVE_SPAN s
# sim s a live mission may fly past its last shot (it is stopped once the shots are taken): the
# pictures and plot exports of a live page took 4 minutes beside a mission on 2 cores
LIVE_MARGIN = 900.0
MISSION_STOP = 30.0   # wall s a live mission has to end (its bag) once told to


def start_live(args, out: pathlib.Path, children) -> tuple[int, pathlib.Path]:
    """Start a mission with --foxglove as child 'mission'; return its port and run folder.

    The mission runs under the sandbox's guard, so it ends with this tool even on a SIGKILL.
    """
    port, run_dir = free_port(), out / time.strftime('run-%Y%m%d-%H%M%S')   # one per look
    cmd = [str(ROOT / 'scripts' / 'run_mission'), args.live, '--duration', str(args.duration),
           '--foxglove', str(port), '--run-dir', str(run_dir), '--max-speed', '1']
    print('lichtblick: starting', ' '.join(cmd), flush=True)
    with open(out / 'run_mission.log', 'w') as log:
        mission = children.start('mission', cmd, stdout=log, stderr=subprocess.STDOUT,
                                 deadline=MISSION_STOP)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            socket.create_connection(('127.0.0.1', port), timeout=1).close()
            return port, run_dir
        except OSError:
            if not mission.alive():
                break
            time.sleep(0.5)
    raise ToolError(f'the mission never served Foxglove on port {port}; see {log.name}')


def parse(argv: list[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    ap = argparse.ArgumentParser(
        prog='scripts/lichtblick', description=__doc__.split('\n\n')[0],
        epilog='Example: scripts/lichtblick ~/src/lichtblick --run-dir runs/latest --at 30 70')
    ap.add_argument('source', type=pathlib.Path, help="a checkout of Lichtblick's source")
    what = ap.add_mutually_exclusive_group(required=True)
    what.add_argument('--run-dir', type=pathlib.Path, help='a run folder (its bag) to open')
    what.add_argument('--live', metavar='SCENARIO',
                      help='start this scenario with --foxglove and watch it live')
    what.add_argument('--build-only', action='store_true', help='build (or find) the app, no more')
    ap.add_argument('--at', type=float, nargs='+', default=[], metavar='T',
                    help='sim times to look at (a bag: seek; --live: wait for them)')
    ap.add_argument('--duration', type=float,
                    help=f'--live: the mission length (default the last --at + {LIVE_MARGIN:g} s:'
                    ' the mission must outlive the shots)')
    ap.add_argument('--wait', type=float, default=40.0,
                    help='wall s to let the app load before each shot (default 40)')
    ap.add_argument('--layout', type=pathlib.Path, default=LAYOUT, help='the layout to open')
    ap.add_argument('--out', type=pathlib.Path, help='where the pictures and report.json go '
                    '(default RUN_DIR/lichtblick, or runs/lichtblick-live)')
    ap.add_argument('--cache', type=pathlib.Path, default=CACHE, help=f'default {CACHE}')
    args = ap.parse_args(argv)
    if args.live:
        last = max(args.at, default=args.wait)
        if args.duration is None:
            args.duration = last + LIVE_MARGIN
        if args.duration < last + LIVE_MARGIN / 2:
            ap.error(f'--duration {args.duration:g} ends too soon after the last shot at '
                     f'{last:g} s: give at least {last + LIVE_MARGIN / 2:g}')
    return args


def look(args, app: pathlib.Path, out: pathlib.Path) -> dict:
    """Serve, browse and judge; return the report."""
    layout = json.loads(args.layout.read_text())
    files = {'layout.json': args.layout.resolve()}
    children = ChildProcesses()
    if args.live:
        port, run_dir = start_live(args, out, children)
        source = f'ds=foxglove-websocket&ds.url=ws://127.0.0.1:{port}'
    else:
        facts = bag_facts(args.run_dir)
        files['run.mcap'] = facts['bag']
        source = None
    try:
        base, server = serve(app, files)
        if source is None:
            source = 'ds=remote-file&ds.url=' + urllib.parse.quote(f'{base}/files/run.mcap', '')
        url = f"{base}/?{source}&layoutUrl={urllib.parse.quote(base + '/files/layout.json', '')}"
        times = args.at or ([] if args.live else [facts['last']])
        cover = None if args.live else [facts['first'] + COVER_SLACK, facts['last'] - COVER_SLACK]
        # live: the page is loaded once, and each shot waits for its sim time and LIVE_WAIT more
        shots = [{'name': f't{t:g}', 'seek': None if args.live else t,
                  'wait': LIVE_WAIT if args.live else args.wait,
                  'sim_time': t, 'cover': cover} for t in times] or \
            [{'name': 'live', 'seek': None, 'wait': args.wait, 'sim_time': None, 'cover': None}]
        job = {'url': url, 'panels': panel_kinds(layout), 'chromium': chromium(),
               'out': str(out), 'shots': shots, 'run_dir': str(run_dir) if args.live else None,
               'load_wait': args.wait if args.live else 0.0}
        (out / 'job.json').write_text(json_text(job, indent=1))
        res = subprocess.run([str(tool_python(args.cache)), str(HERE / 'browse.py'),
                              str(out / 'job.json'), str(out / 'result.json')])
        if res.returncode:
            raise ToolError(f'the browser driver failed (exit {res.returncode})')
        result = json.loads((out / 'result.json').read_text())
    finally:
        children.stop_all(timeout=MISSION_STOP)
    problems = []
    for shot, spec in zip(result['shots'], shots, strict=True):
        t = spec['sim_time']
        if args.live:   # the plots hold what came since the app connected, up to the picture
            now = shot.get('sim_time_at_picture') or t or 0.0
            expect = {'from': None, 'to': now - LIVE_SPAN, 'events': False, 'scene_colours': 12}
        else:
            expect = {'from': facts['first'], 'to': facts['last'], 'scene_colours': 12,
                      'events': any(e <= t for e in facts['events'])}
        shot['problems'] = judge_shot(shot, expect)
        problems += shot['problems']
    return {'url': url, 'shots': result['shots'], 'problems': problems,
            'console': [m for m in result['console'] if m['type'] != 'log']}


def main(argv: list[str] | None = None) -> int:
    """Build, serve, browse, judge; 0 when every panel shows what it should, else 1."""
    args = parse(argv)
    try:
        # what needs the registries first (the re-executed process finds both made)
        app = build(args.source.resolve(), args.cache)
        if args.build_only:
            print(app)
            return 0
        tool_python(args.cache)
        isolation.ensure_isolated(shared=False)   # loopback only from here, Chromium included
        out = args.out or (args.run_dir / 'lichtblick' if args.run_dir else
                           ROOT / 'runs' / 'lichtblick-live')
        out.mkdir(parents=True, exist_ok=True)
        report = look(args, app, out)
    except (ToolError, FileNotFoundError, ValueError) as exc:
        print(f'lichtblick: error: {exc}', file=sys.stderr)
        return 2
    (out / 'report.json').write_text(json_text(report, indent=1))
    for p in report['problems']:
        print(f'lichtblick: problem: {p}')
    print(f"lichtblick: {len(report['shots'])} shot(s) in {out}; "
          f"{len(report['problems'])} problem(s); report {out / 'report.json'}")
    return 1 if report['problems'] else 0


if __name__ == '__main__':
    sys.exit(main())
