"""House style: ruff over the repo (PEP 8 at 99 columns, single quotes, sorted imports, and
PEP 257 docstrings in the imperative mood on every public module, class and function of the
packages: pyproject.toml)."""

import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def test_ruff_is_clean():
    ruff = shutil.which('ruff') or str(pathlib.Path(sys.executable).with_name('ruff'))
    res = subprocess.run([ruff, 'check', '--no-cache', str(ROOT)], capture_output=True,
                         text=True, cwd=ROOT)
    assert res.returncode == 0, res.stdout + res.stderr
