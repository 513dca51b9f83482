"""The campaign command: check the arguments and the spec, then run.

scripts/campaign SPEC.yaml [--out DIR] [--workers N | --scheduler ADDRESS] [--cases K]
[--resume] [--verify-distributed K]
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import sys

from swarmlift.exitcodes import ExitCode
from swarmlift_experiments.campaign.runner import run_campaign
from swarmlift_experiments.campaign.spec import SpecError, load_spec
from swarmlift_ros.share import share_path


def main(argv: list[str] | None = None) -> int:
    """Check the arguments and the spec, then run the campaign; return the exit code."""
    ap = argparse.ArgumentParser(prog='campaign', description=__doc__.splitlines()[0])
    ap.add_argument('spec', help='campaign spec (YAML), or the name of a shipped one')
    ap.add_argument('--out', help='results folder (default: campaigns/<name>)')
    where = ap.add_mutually_exclusive_group()
    where.add_argument('--workers', type=int, default=2,
                       help='local cluster worker processes (default 2)')
    where.add_argument('--scheduler', help='a Dask scheduler address (tcp://host:port)')
    ap.add_argument('--cases', type=int, help='only the first K cases of the spec')
    ap.add_argument('--resume', action='store_true', help='skip the cases already in --out')
    ap.add_argument('--verify-distributed', type=int, metavar='K', default=0,
                    help='then run K drawn cases through the lock-step ROS system and compare')
    ap.add_argument('--law', help='fly every case with this law (swarmlift.laws: a name, '
                    'module:Class or file.py:Class), on the same draws')
    ap.add_argument('--quiet', action='store_true', help='no progress line')
    args = ap.parse_args(argv)
    problems = []
    if args.workers is not None and not 1 <= args.workers <= 256:
        problems.append(f'--workers must be in [1, 256], got {args.workers}')
    if args.cases is not None and args.cases < 1:
        problems.append(f'--cases must be >= 1, got {args.cases}')
    if args.verify_distributed < 0:
        problems.append('--verify-distributed must be >= 0')
    path = pathlib.Path(args.spec)
    if not path.is_file():
        shipped = share_path('swarmlift_experiments', 'campaigns', f'{path.stem}.yaml')
        path = shipped if shipped.is_file() else path
    try:
        spec = load_spec(path)
    except SpecError as exc:
        problems += [f'{path}: {e}' for e in exc.errors]
        spec = None
    if spec is not None and args.law:
        from swarmlift import laws
        try:
            laws.resolve(args.law)
        except laws.LawError as exc:
            problems.append(f'--law: {exc}')
        if 'law' in spec.vary:
            problems.append('--law: the spec varies the law itself (vary.law)')
        spec = dataclasses.replace(spec, base_raw={**spec.base_raw, 'law': args.law},
                                   bases={k: {**v, 'law': args.law}
                                          for k, v in spec.bases.items()})
    if problems:
        for p in problems:
            print(f'campaign: error: {p}', file=sys.stderr)
        return ExitCode.BAD_INPUT
    from swarmlift_sandbox import isolation
    isolation.ensure_isolated(shared=False)  # the cluster talks on loopback only
    out = pathlib.Path(args.out or f'campaigns/{spec.name}')
    return run_campaign(spec, out, args)


if __name__ == '__main__':
    sys.exit(main())
