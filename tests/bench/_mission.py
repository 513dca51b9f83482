"""What the benchmarks share: a nominal scenario with n agents and the launcher command."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path[:0] = [str(ROOT / 'swarmlift'), str(ROOT / 'sim_node'), str(ROOT / 'agent_node')]


def nominal_with(tmp: str, n: int) -> pathlib.Path:
    """A scenario file in ``tmp``: the nominal mission with n agents."""
    scen = pathlib.Path(tmp) / f'nominal_n{n}.yaml'
    scen.write_text(f'extends: {ROOT / "scenarios/nominal.yaml"}\nname: nominal_n{n}\n'
                    f'physics: {{n: {n}}}\n')
    return scen


def launcher(scen: pathlib.Path, duration: float, run_dir: pathlib.Path, *extra: str):
    return [sys.executable, '-m', 'swarmlift.launcher', str(scen), '--duration', str(duration),
            '--run-dir', str(run_dir), '--quiet', *extra]
