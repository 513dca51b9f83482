"""What the benchmarks share: a nominal scenario with n agents and the launcher command."""

import contextlib
import os
import pathlib
import platform
import subprocess
import sys

from swarmlift_sandbox.children import cpu_seconds

ROOT = pathlib.Path(__file__).resolve().parents[1]


def machine() -> str:
    """The machine a benchmark's figures come from: the CPU's model name, its cores and the
    Python version (the first line every benchmark prints)."""
    cpu = next((ln.split(':', 1)[1].strip() for ln in
                pathlib.Path('/proc/cpuinfo').read_text().splitlines()
                if ln.startswith('model name')), platform.processor() or platform.machine())
    return f'{cpu}, {os.cpu_count()} cores; python {platform.python_version()}'


def nominal_with(tmp: str, n: int) -> pathlib.Path:
    """A scenario file in ``tmp``: the nominal mission with n agents."""
    scen = pathlib.Path(tmp) / f'nominal_n{n}.yaml'
    scen.write_text(f'extends: {ROOT / "swarmlift/scenarios/nominal.yaml"}\nname: nominal_n{n}\n'
                    f'physics: {{n: {n}}}\n')
    return scen


def launcher(scen: pathlib.Path, duration: float, run_dir: pathlib.Path, *extra: str):
    return [sys.executable, '-m', 'swarmlift_bringup.launcher', str(scen), '--duration',
            str(duration), '--run-dir', str(run_dir), '--quiet', *extra]


@contextlib.contextmanager
def cpu_hogs(count: int = 2):
    """``count`` busy loops in this benchmark's own session while the block runs (so that the
    scheduler does not shield the mission from them), ended by their PIDs."""
    hogs = [subprocess.Popen([sys.executable, '-c', 'while True: pass']) for _ in range(count)]
    try:
        yield hogs
    finally:
        for h in hogs:
            h.kill()
            h.wait()


def proc_cpu(pids) -> float:
    """CPU seconds (user + system, every thread) the processes ``pids`` have used so far, from
    /proc (a process that has ended counts 0)."""
    return sum(cpu_seconds(pid) for pid in pids)
