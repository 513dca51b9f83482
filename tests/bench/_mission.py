"""What the benchmarks share: a nominal scenario with n agents and the launcher command."""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def nominal_with(tmp: str, n: int) -> pathlib.Path:
    """A scenario file in ``tmp``: the nominal mission with n agents."""
    scen = pathlib.Path(tmp) / f'nominal_n{n}.yaml'
    scen.write_text(f'extends: {ROOT / "swarmlift/scenarios/nominal.yaml"}\nname: nominal_n{n}\n'
                    f'physics: {{n: {n}}}\n')
    return scen


def launcher(scen: pathlib.Path, duration: float, run_dir: pathlib.Path, *extra: str):
    return [sys.executable, '-m', 'swarmlift_bringup.launcher', str(scen), '--duration',
            str(duration), '--run-dir', str(run_dir), '--quiet', *extra]
