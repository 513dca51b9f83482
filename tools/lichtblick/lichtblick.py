"""Open a swarmlift bag or a live mission in Lichtblick, in headless Chromium, and judge it.

A developer's tool, not part of setup or CI (the source comes from GitHub, which they cannot
reach): scripts/lichtblick --help. Given a checkout of Lichtblick's source it

- builds the web app once, with our patch set (lichtblick.patch beside this file: every
  departure from Lichtblick's lockfile, each with its reason) applied to a copy, and caches it;
- serves the app, the bag and the layout on 127.0.0.1, answering Range requests with CORS
  headers (the app reads a remote bag by ranges; Python's http.server does neither);
- opens them in headless Chromium through Playwright (browse.py, in a virtual environment of
  its own), seeking to the chosen sim times, or against a mission it starts with --foxglove;
- writes a screenshot of the layout and of each panel, and report.json: the console's errors
  and warnings, whether each panel has data, and each plot's sim-time range;
- exits 1 when a panel shows nothing, a plot does not cover the bag, or the console reports a
  problem with our layout or our messages.

Everything runs in a loopback-only network namespace of its own (swarmlift_sandbox.isolation):
Chromium's own calls home go nowhere, and a live mission's ROS processes stay in it too.
"""

from __future__ import annotations

import argparse
import hashlib
import http.server
import json
import os
import pathlib
import resource
import shutil
import socket
import subprocess
import sys
import threading
import time
import urllib.parse

from swarmlift_sandbox import isolation
from swarmlift_sandbox.children import ChildProcesses

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
PATCH = HERE / 'lichtblick.patch'
REQUIREMENTS = HERE / 'requirements.txt'
LAYOUT = ROOT / 'swarmlift_viewer' / 'foxglove' / 'swarmlift_layout.json'
CACHE = pathlib.Path(os.environ.get('XDG_CACHE_HOME', pathlib.Path.home() / '.cache')) / \
    'swarmlift' / 'lichtblick'
# left out of the copy that is built: the checkout's history and what a build leaves
SKIP = {'.git', 'node_modules', '.webpack', '.yarn-cache'}
# a console message is about us when it names one of these (topics, types, frames, the layout)
OURS = ('/payload/', '/swarm/', '/sim/', '/agent_', '/diagnostics', 'payload_msgs',
        'visualization_msgs', 'MarkerArray', 'TransformStamped', 'frame', 'Frame', 'layout',
        'schema', 'Schema', 'decode', 'deserializ', 'WebSocket', 'ws:')
COVER_SLACK = 1.0   # s: a plot covers the bag when it reaches this near both ends
STARTUP = 20.0      # wall s after a page load in which a warning of ours is not counted
LIVE_WAIT = 3.0     # wall s a live shot waits once the mission reached its sim time
LIVE_SPAN = 5.0     # s: a live plot shows at least the last LIVE_SPAN s
# sim s a live mission may fly past its last shot (it is stopped once the shots are taken): the
# pictures and plot exports of a live page took 4 minutes beside a mission on 2 cores
LIVE_MARGIN = 900.0
MISSION_STOP = 30.0   # wall s a live mission has to end (its bag) once told to


class ToolError(RuntimeError):
    """Something this tool needs is missing or failed; the message says what to do."""


def run(cmd: list[str], cwd: pathlib.Path, env: dict, log: pathlib.Path, what: str) -> float:
    """Run a build step with its output in ``log``; return its wall seconds."""
    print(f'lichtblick: {what} (output in {log})', flush=True)
    t0 = time.monotonic()
    with open(log, 'a') as f:
        res = subprocess.run(cmd, cwd=cwd, env=env, stdout=f, stderr=subprocess.STDOUT)
    if res.returncode:
        raise ToolError(f'{what} failed (exit {res.returncode}); see the end of {log}')
    return time.monotonic() - t0


def source_key(src: pathlib.Path) -> str:
    """Return a key of the source's commit (or its manifests) and our patch set."""
    h = hashlib.sha256(PATCH.read_bytes())
    try:
        h.update(subprocess.run(['git', '-C', str(src), 'rev-parse', 'HEAD'], check=True,
                                capture_output=True).stdout)
    except (OSError, subprocess.CalledProcessError):
        for name in ('package.json', 'yarn.lock'):
            h.update((src / name).read_bytes())
    return h.hexdigest()[:16]


def build(src: pathlib.Path, cache: pathlib.Path) -> pathlib.Path:
    """Return the built web app of ``src`` with our patches, building it on first use."""
    if not (src / 'package.json').is_file() or not (src / 'web').is_dir():
        raise ToolError(f'{src}: not a Lichtblick checkout (no package.json and web/)')
    tree = cache / f'build-{source_key(src)}'
    app = tree / 'web' / '.webpack'
    if (tree / 'built.json').is_file():
        return app
    for tool in ('node', 'corepack', 'git'):
        if shutil.which(tool) is None:
            raise ToolError(f'{tool} not found: the build needs Node.js 20 with corepack, and git')
    work = tree.with_name(tree.name + '.partial')
    shutil.rmtree(work, ignore_errors=True)
    print(f'lichtblick: copying {src} to {work}', flush=True)
    shutil.copytree(src, work, ignore=lambda d, names: [n for n in names if n in SKIP])
    log = work / 'swarmlift-build.log'
    registry = subprocess.run(['npm', 'config', 'get', 'registry'], capture_output=True,
                              text=True).stdout.strip().rstrip('/') or 'https://registry.npmjs.org'
    env = dict(os.environ,
               # corepack fetches yarn itself; from the npm registry, without asking
               COREPACK_NPM_REGISTRY=registry, COREPACK_ENABLE_DOWNLOAD_PROMPT='0',
               COREPACK_HOME=str(cache / 'corepack'),
               # the desktop app's Electron binary comes from GitHub; the web app needs none
               ELECTRON_SKIP_BINARY_DOWNLOAD='1')
    steps = {}
    steps['patch'] = run(['git', 'apply', '--whitespace=nowarn', str(PATCH)], work, env, log,
                         'applying our patch set')
    steps['install'] = run(['corepack', 'yarn', 'install'], work, env, log,
                           'installing the dependencies (1-3 min)')
    rss_install = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    steps['build'] = run(['corepack', 'yarn', 'web:build:prod'], work, env, log,
                         'building the web app (2-4 min, 3 GB)')
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    shutil.rmtree(tree, ignore_errors=True)
    work.rename(tree)
    facts = {'seconds': {k: round(v) for k, v in steps.items()},
             'largest_process_mb': round(peak / 1024),
             'largest_install_process_mb': round(rss_install / 1024),
             'app_mb': round(sum(p.stat().st_size for p in app.rglob('*')) / 2 ** 20)}
    (tree / 'built.json').write_text(json.dumps(facts, indent=1))
    print(f'lichtblick: built in {tree}: {facts}', flush=True)
    return app


def tool_python(cache: pathlib.Path) -> pathlib.Path:
    """Return the Python of the tool's own environment (Playwright), made on first use."""
    key = hashlib.sha256(REQUIREMENTS.read_bytes()).hexdigest()[:12]
    venv = cache / f'venv-{key}'
    python = venv / 'bin' / 'python'
    if python.exists():
        return python
    print(f'lichtblick: making the browser driver environment {venv}', flush=True)
    subprocess.run([sys.executable, '-m', 'venv', str(venv)], check=True)
    res = subprocess.run([str(python), '-m', 'pip', 'install', '-q', '-r', str(REQUIREMENTS)])
    if res.returncode:
        shutil.rmtree(venv, ignore_errors=True)
        raise ToolError(f'pip could not install {REQUIREMENTS}')
    return python


def chromium() -> str:
    """Return the Chromium binary (Debian's: Playwright's own download is out of reach)."""
    for name in ('chromium', 'chromium-browser'):
        path = shutil.which(name)
        if path:
            return path
    raise ToolError('no chromium on PATH: apt-get install chromium')


class Files(http.server.SimpleHTTPRequestHandler):
    """Serve the app at / and the named files under /files/, by ranges, with CORS."""

    app: pathlib.Path
    files: dict[str, pathlib.Path]

    def translate_path(self, path: str) -> str:
        """Map /files/NAME to its file, anything else into the app."""
        rel = urllib.parse.unquote(urllib.parse.urlsplit(path).path)
        if rel.startswith('/files/'):
            found = self.files.get(rel[len('/files/'):])
            return str(found) if found else '/nonexistent'
        target = (self.app / rel.lstrip('/')).resolve()
        return str(target) if target.is_relative_to(self.app) else '/nonexistent'

    def end_headers(self) -> None:
        """Add the CORS and range headers the app's remote-file reader needs."""
        self.send_header('Access-Control-Allow-Origin', '*')
        self.send_header('Access-Control-Allow-Headers', 'Range')
        self.send_header('Access-Control-Expose-Headers',
                         'Content-Range, Content-Length, Accept-Ranges')
        self.send_header('Accept-Ranges', 'bytes')
        super().end_headers()

    def do_OPTIONS(self) -> None:   # noqa: N802 (http.server's naming)
        """Answer a CORS preflight."""
        self.send_response(204)
        self.end_headers()

    def do_GET(self) -> None:   # noqa: N802
        """Send a file, or the byte range of it asked for (206)."""
        try:
            self._get()
        except (BrokenPipeError, ConnectionResetError):
            pass   # the app drops a range reader it no longer needs: nothing to answer

    def _get(self) -> None:
        spec = self.headers.get('Range', '')
        path = pathlib.Path(self.translate_path(self.path))
        if not spec.startswith('bytes=') or not path.is_file():
            return super().do_GET()
        size = path.stat().st_size
        first, _, last = spec[len('bytes='):].split(',')[0].partition('-')
        start = int(first) if first else max(0, size - int(last))
        end = min(int(last), size - 1) if first and last else size - 1
        if start >= size or start > end:
            self.send_response(416)
            self.send_header('Content-Range', f'bytes */{size}')
            self.end_headers()
            return
        self.send_response(206)
        self.send_header('Content-Type', self.guess_type(str(path)))
        self.send_header('Content-Range', f'bytes {start}-{end}/{size}')
        self.send_header('Content-Length', str(end - start + 1))
        self.end_headers()
        with open(path, 'rb') as f:
            f.seek(start)
            left = end - start + 1
            while left > 0:
                chunk = f.read(min(left, 1 << 20))
                if not chunk:
                    break
                self.wfile.write(chunk)
                left -= len(chunk)

    def log_message(self, *args) -> None:
        """Keep the requests out of the output."""


def serve(app: pathlib.Path, files: dict[str, pathlib.Path]) -> tuple[str, object]:
    """Serve on a free port of 127.0.0.1; return the base URL and the server."""
    handler = type('Handler', (Files,), {'app': app.resolve(), 'files': files})
    server = http.server.ThreadingHTTPServer(('127.0.0.1', 0), handler)
    server.daemon_threads = True
    threading.Thread(target=server.serve_forever, daemon=True).start()
    return f'http://127.0.0.1:{server.server_address[1]}', server


def bag_facts(run_dir: pathlib.Path) -> dict:
    """Return what a bag holds that the judge needs: its sim-time span and event times."""
    from swarmlift_bags import bag
    path = bag.bag_path(run_dir)
    bag.require_finished(path)
    stamps, events = [], []
    with open(path, 'rb') as f, bag.reading(path):
        for _, channel, msg in bag.open_reader(f).iter_messages(
                topics=['/payload/state', '/sim/events']):
            (stamps if channel.topic == '/payload/state' else events).append(msg.log_time / 1e9)
    if not stamps:
        raise ToolError(f'{path}: no /payload/state in the bag')
    return {'bag': path, 'first': min(stamps), 'last': max(stamps), 'events': sorted(events)}


def panel_kinds(layout: dict) -> dict[str, str]:
    """Return each panel id of a layout with its kind (the id's part before '!')."""
    return {pid: pid.split('!')[0] for pid in layout['configById']}


def judge_shot(shot: dict, expect: dict) -> list[str]:
    """Return what is wrong with one shot; ``expect`` says what the data holds at its time."""
    bad = []
    for pid, p in shot['panels'].items():
        where = f"{shot['name']}: {pid}"
        if not p['found']:
            bad.append(f'{where}: the panel is not on the page')
            continue
        text = p.get('text', '')
        if p['kind'] == 'Plot':
            export = p.get('csv', {})
            series = export.get('series', {})
            if not export.get('rows'):
                bad.append(f"{where}: the plot has no data ({p.get('csv_error', 'empty export')})")
            for label, s in series.items():   # against time (an index plot: this message)
                late = expect['from'] is not None and s['first'] > expect['from'] + COVER_SLACK
                if late or s['last'] < expect['to'] - COVER_SLACK:
                    want = f"{expect['from']:.1f}-" if expect['from'] is not None else 'up to '
                    bad.append(f"{where}: {label} covers {s['first']:.1f}-{s['last']:.1f} s, "
                               f"not {want}{expect['to']:.1f} s")
        elif p['kind'] == '3D':
            if p.get('colours', 0) < expect['scene_colours']:
                bad.append(f"{where}: the scene shows nothing ({p.get('colours')} colours)")
        elif p['kind'] == 'DiagnosticSummary':
            if 'sim_node' not in text:
                bad.append(f'{where}: no sim status')
        elif p['kind'] == 'RawMessages':
            if expect['events'] and 'kind' not in text:
                bad.append(f'{where}: no event shown though the bag has one by then')
        for err in p.get('settings_errors', []):
            bad.append(f'{where}: its settings mark an error: {err[:300]}')
        if 'Waiting for' in text and p['kind'] != 'RawMessages':
            bad.append(f'{where}: waiting for data')
    for m in shot['console']:
        # a warning while the app starts, before the first message of a topic, is no fault
        startup = m['type'] == 'warning' and m['at'] - shot['started'] < STARTUP
        if m['type'] in ('error', 'warning', 'pageerror') and not startup and \
                any(w in m['text'] for w in OURS):
            bad.append(f"{shot['name']}: console {m['type']}: {m['text'][:300]}")
    return bad


def free_port() -> int:
    """Return a TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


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
        (out / 'job.json').write_text(json.dumps(job, indent=1))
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
    (out / 'report.json').write_text(json.dumps(report, indent=1))
    for p in report['problems']:
        print(f'lichtblick: problem: {p}')
    print(f"lichtblick: {len(report['shots'])} shot(s) in {out}; "
          f"{len(report['problems'])} problem(s); report {out / 'report.json'}")
    return 1 if report['problems'] else 0


if __name__ == '__main__':
    sys.exit(main())
