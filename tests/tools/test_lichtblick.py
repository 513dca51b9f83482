"""The Lichtblick tool's parts that need no browser (tools/lichtblick): the file server the app
reads bags from, the judge of what the panels showed, what it reads from a bag, the patch set.

The browser itself (Chromium, Playwright, a built app) is not on CI's machine: the tool is run by
hand, and docs/lichtblick.md says with what and what it found.
"""

import importlib.util
import json
import pathlib
import subprocess
import sys
import time
import urllib.error
import urllib.request

import pytest

from swarmlift_sandbox.children import running

ROOT = pathlib.Path(__file__).resolve().parents[2]
TOOL = ROOT / 'tools' / 'lichtblick'


def tool_module(name: str):
    """Import one of the tool's modules as ``python tools/lichtblick/lichtblick.py`` would."""
    if str(TOOL) not in sys.path:
        sys.path.insert(0, str(TOOL))   # a script's folder is first on its path
    return importlib.import_module(name)


@pytest.fixture(scope='module')
def lb():
    return tool_module('lichtblick')


@pytest.fixture(scope='module')
def judge():
    return tool_module('judge')


@pytest.fixture(scope='module')
def rangeserver():
    return tool_module('rangeserver')


def get(url: str, headers: dict | None = None, method: str = 'GET'):
    req = urllib.request.Request(url, headers=headers or {}, method=method)
    try:
        with urllib.request.urlopen(req, timeout=10) as res:
            return res.status, dict(res.headers), res.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


def test_the_server_answers_ranges_with_cors_and_serves_nothing_else(rangeserver,
                                                                          tmp_path):
    """Byte ranges (first-last, open-ended, suffix) as 206 with Content-Range, CORS headers on
    every answer and a preflight, 416 past the end; the app's files at /, the named files under
    /files/, and nothing outside the app's folder."""
    app = tmp_path / 'app'
    app.mkdir()
    (app / 'index.html').write_text('<html>app</html>')
    (tmp_path / 'secret').write_text('not served')
    data = bytes(range(256)) * 40
    (tmp_path / 'run.mcap').write_bytes(data)
    base, server = rangeserver.serve(app, {'run.mcap': tmp_path / 'run.mcap'})
    try:
        assert base.startswith('http://127.0.0.1:')
        status, headers, body = get(base + '/files/run.mcap', {'Range': 'bytes=10-19'})
        assert (status, body) == (206, data[10:20])
        assert headers['Content-Range'] == f'bytes 10-19/{len(data)}'
        assert headers['Access-Control-Allow-Origin'] == '*'
        assert 'Content-Range' in headers['Access-Control-Expose-Headers']
        assert get(base + '/files/run.mcap', {'Range': 'bytes=10000-'})[2] == data[10000:]
        assert get(base + '/files/run.mcap', {'Range': 'bytes=-5'})[2] == data[-5:]
        assert get(base + '/files/run.mcap', {'Range': f'bytes={len(data)}-'})[0] == 416
        status, headers, body = get(base + '/files/run.mcap')
        assert (status, body) == (200, data) and headers['Accept-Ranges'] == 'bytes'
        status, headers, _ = get(base + '/files/run.mcap', method='OPTIONS')
        assert status == 204 and headers['Access-Control-Allow-Headers'] == 'Range'
        assert get(base + '/')[2] == b'<html>app</html>'
        assert get(base + '/files/secret')[0] == 404
        assert get(base + '/../secret')[0] == 404
        assert get(base + '/%2e%2e/secret')[0] == 404
    finally:
        server.shutdown()


def shot(panels: dict, console=()) -> dict:
    return {'name': 't30', 'started': 100.0, 'panels': panels, 'console': list(console)}


def plot(first: float, last: float, rows: int = 10) -> dict:
    return {'kind': 'Plot', 'found': True, 'text': '', 'settings_errors': [],
            'csv': {'rows': rows, 'series': {'a': {'count': rows, 'first': first,
                                                   'last': last}}}}


EXPECT = {'from': 0.0, 'to': 80.0, 'events': False, 'scene_colours': 12}


def test_the_judge_fails_what_a_person_would_find_wrong(judge):
    """A plot short of the bag, a plot without data, an empty scene, a missing panel, an error
    the panel's settings mark, a persistent warning naming our frame, and an event panel empty
    though the bag had an event by then are each a problem; a startup warning is not."""
    good = {'Plot!a': plot(0.0, 80.0), 'Plot!idx': {**plot(0, 0), 'csv': {'rows': 7}},
            '3D!s': {'kind': '3D', 'found': True, 'colours': 300, 'text': ''},
            'DiagnosticSummary!d': {'kind': 'DiagnosticSummary', 'found': True,
                                    'text': 'swarmlift: sim_node: swarm t = 30 s'},
            'RawMessages!e': {'kind': 'RawMessages', 'found': True,
                              'text': 'Waiting for next message...'}}
    startup = {'type': 'warning', 'at': 101.0,
               'text': '[general > followTf] Frame payload not found'}
    assert judge.judge_shot(shot(good, [startup]), EXPECT) == []
    cases = {
        'covers 0.0-55.0 s': {'Plot!a': plot(0.0, 55.0)},
        'covers 9.0-80.0 s': {'Plot!a': plot(9.0, 80.0)},
        'the plot has no data': {'Plot!a': {**plot(0, 80, rows=0), 'csv': {'rows': 0}}},
        'the scene shows nothing': {'3D!s': {'kind': '3D', 'found': True, 'colours': 5}},
        'not on the page': {'3D!s': {'kind': '3D', 'found': False}},
        'no sim status': {'DiagnosticSummary!d': {'kind': 'DiagnosticSummary', 'found': True,
                                                  'text': 'recorder 7: run.mcap'}},
        'settings mark an error': {'Plot!a': {**plot(0, 80), 'settings_errors': ['bad path']}},
    }
    for needle, change in cases.items():
        got = judge.judge_shot(shot({**good, **change}), EXPECT)
        assert len(got) == 1 and needle in got[0], (needle, got)
    late = {**startup, 'at': 100.0 + judge.STARTUP + 1}
    got = judge.judge_shot(shot(good, [late]), EXPECT)
    assert len(got) == 1 and 'Frame payload not found' in got[0]
    foreign = {'type': 'warning', 'at': 200.0, 'text': 'extension registry unreachable'}
    assert judge.judge_shot(shot(good, [foreign]), EXPECT) == []   # reported, not ours
    got = judge.judge_shot(shot(good), {**EXPECT, 'events': True})
    assert len(got) == 1 and 'no event shown' in got[0]


@pytest.mark.ros
@pytest.mark.slow
def test_the_bag_facts_are_the_payloads_span_and_the_event_times(judge, case1_bag):
    """The span the plots must cover is the bag's /payload/state; the events are /sim/events."""
    facts = judge.bag_facts(case1_bag[0])
    assert facts['bag'] == case1_bag[0] / 'run.mcap'
    assert facts['first'] == 0.0 and facts['last'] == pytest.approx(
        json.loads((case1_bag[0] / 'summary.json').read_text())['summary']['duration'], abs=0.02)
    assert facts['events'] and facts['events'][-1] <= facts['last'] + 1e-9


def test_the_patch_set_says_why_and_applies_to_the_lockfile_it_names(tmp_path):
    """Each departure from Lichtblick's lockfile has its reason in the patch set's header, and
    the patch applies to a package.json holding the lines it was made against (its own
    context, in a JSON skeleton)."""
    text = (TOOL / 'lichtblick.patch').read_text()
    header = text[:text.index('\ndiff --git a/')]
    for name in ('@lichtblick/eslint-plugin', '@lichtblick/rosbag2 ', '@lichtblick/rosbag2-web',
                 '@lichtblick/tsconfig', 'flatbuffers_reflection', 'moduleResolution'):
        assert name in header, name
    tree = tmp_path / 'src'
    (tree / 'patches').mkdir(parents=True)
    start = text.index('--- a/package.json')
    hunk = text[start:text.index('\ndiff --git a/', start)]
    before = [ln[1:] for ln in hunk.splitlines()[3:] if ln[:1] in (' ', '-')]
    (tree / 'package.json').write_text('{\n  "resolutions": {\n' + '\n'.join(before) +
                                       '\n    "@zz": "0"\n  }\n}\n')
    subprocess.run(['git', 'apply', '--whitespace=nowarn', str(TOOL / 'lichtblick.patch')],
                   cwd=tree, check=True)
    doc = json.loads((tree / 'package.json').read_text())
    assert doc['resolutions']['flatbuffers_reflection'] == '0.0.7'
    assert doc['resolutions']['@lichtblick/tsconfig'].startswith('patch:')
    patch = next((tree / 'patches').glob('@lichtblick-tsconfig-*.patch')).read_text()
    assert '+    "moduleResolution": "bundler",' in patch


def test_the_scene_measure_counts_colours_not_pixels(tmp_path):
    """The 3D panel's measure of 'shows something': an empty view is one colour however large,
    a drawn one as many as it has (to 4 bits a channel)."""
    from PIL import Image
    spec = importlib.util.spec_from_file_location('browse_tool', TOOL / 'browse.py')
    browse = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(browse)   # without Playwright: it is imported where it is used
    blank = Image.new('RGB', (300, 200), (240, 240, 240))
    blank.save(tmp_path / 'blank.png')
    assert browse.colours(str(tmp_path / 'blank.png')) == 1
    drawn = blank.copy()
    for i in range(20):
        drawn.paste((16 * (i % 16), 40 + 10 * i, 255 - 12 * i), (10 * i, 50, 10 * i + 8, 150))
    drawn.save(tmp_path / 'drawn.png')
    assert browse.colours(str(tmp_path / 'drawn.png')) == 21


def test_a_live_look_outlives_its_shots_and_a_bag_look_names_one_source(lb, capsys):
    """The live mission flies LIVE_MARGIN past the last shot unless told, and a length that ends
    too soon after it is refused; a bag, a live mission and a build are one of three."""
    args = lb.parse(['src', '--live', 'case1_obstacle', '--at', '30', '45'])
    assert args.duration == 45 + lb.LIVE_MARGIN
    with pytest.raises(SystemExit):
        lb.parse(['src', '--live', 'case1_obstacle', '--at', '30', '--duration', '60'])
    assert 'ends too soon after the last shot' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        lb.parse(['src', '--live', 'nominal', '--run-dir', 'runs/latest'])
    assert lb.parse(['src', '--run-dir', 'runs/latest']).duration is None


FAKE_MISSION = '''#!/usr/bin/env python3
"""Stand in for scripts/run_mission: serve --foxglove PORT, write our pid, ignore SIGINT."""
import os, pathlib, signal, socket, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)
argv = sys.argv
port = int(argv[argv.index('--foxglove') + 1])
run_dir = pathlib.Path(argv[argv.index('--run-dir') + 1])
run_dir.mkdir(parents=True)
(run_dir / 'pid').write_text(str(os.getpid()))
s = socket.socket()
s.bind(('127.0.0.1', port))
s.listen()
while True:
    time.sleep(1)
'''

KILLED_TOOL = """
import importlib, pathlib, sys, time
sys.path.insert(0, str(pathlib.Path(sys.argv[1]).parent))
lb = importlib.import_module('lichtblick')
lb.ROOT = pathlib.Path(sys.argv[2])
lb.MISSION_STOP = 2.0
args = lb.parse(['src', '--live', 'nominal', '--at', '5'])
port, run_dir = lb.start_live(args, pathlib.Path(sys.argv[2]), lb.ChildProcesses())
print('RUN', run_dir, flush=True)
time.sleep(600)
"""


def test_a_live_mission_ends_with_the_tool_even_when_the_tool_is_sigkilled(tmp_path):
    """The tool starts its live mission under the sandbox's guard: a SIGKILL of the tool ends
    the mission too, even one that ignores SIGINT (the guard goes on to SIGTERM)."""
    fake = tmp_path / 'scripts' / 'run_mission'
    fake.parent.mkdir()
    fake.write_text(FAKE_MISSION)
    fake.chmod(0o755)
    tool = subprocess.Popen([sys.executable, '-c', KILLED_TOOL, str(TOOL / 'lichtblick.py'),
                             str(tmp_path)], stdout=subprocess.PIPE, text=True)
    try:
        line = ''
        while not line.startswith('RUN '):
            line = tool.stdout.readline()
        run_dir = pathlib.Path(line[4:].strip())
        pid = int((run_dir / 'pid').read_text())
        assert pathlib.Path(f'/proc/{pid}').exists()
    finally:
        tool.kill()
        tool.wait()
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline and running(pid):
        time.sleep(0.1)
    assert not running(pid), 'the live mission outlived the SIGKILLed tool'

