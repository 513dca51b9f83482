"""Make what the Lichtblick tool looks with: the web app, the browser driver, the browser.

The web app is built once per Lichtblick commit and patch set (lichtblick.patch beside this
file: every departure from Lichtblick's lockfile, each with its reason) from a copy of the
checkout, and cached; the driver (Playwright, requirements.txt) gets a virtual environment of
its own; Chromium is Debian's.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import time

from swarmlift.files import json_text

HERE = pathlib.Path(__file__).resolve().parent
PATCH = HERE / 'lichtblick.patch'
REQUIREMENTS = HERE / 'requirements.txt'
CACHE = pathlib.Path(os.environ.get('XDG_CACHE_HOME', pathlib.Path.home() / '.cache')) / \
    'swarmlift' / 'lichtblick'
# left out of the copy that is built: the checkout's history and what a build leaves
SKIP = {'.git', 'node_modules', '.webpack', '.yarn-cache'}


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
    (tree / 'built.json').write_text(json_text(facts, indent=1))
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
