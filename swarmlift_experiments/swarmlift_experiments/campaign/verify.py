"""Fly some cases again as distributed missions and check that each equals its in-process row."""

from __future__ import annotations

import json
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import yaml

from swarmlift.exitcodes import ExitCode
from swarmlift.scenario import build
from swarmlift_experiments.campaign.journal import same_value
from swarmlift_experiments.campaign.spec import Spec, case_scenario

# fields of a summary that the lock-step ROS run must reproduce exactly
EXACT = ('final_position_error', 'final_azimuth_deg', 'final_elevation_deg',
         'final_tilt_error_deg', 'max_angular_rate', 'settle_time_position',
         'settle_time_attitude', 'min_obstacle_to_payload', 'min_obstacle_to_agents',
         'min_obstacle_to_cables', 'min_agent_separation', 'agents_lost', 'duration')


def verify_distributed(spec: Spec, out: pathlib.Path, rows: list[dict], k: int) -> int:
    """Fly k of the cases again as distributed missions and compare their summaries.

    Run k of the cases again through scripts/run_mission (lock-step, real processes) and
    compare each summary with the in-process run of the same case.

    A scheduled failure is a SIGKILL of the agent's process there, which the sim declares
    lost after ``loss_timeout`` of silence, at a tick a little after the scheduled one (the
    launcher kills when it hears that sim time). So the comparison is with the in-process run
    of the case with each loss (and recovery) at the tick where the sim declared it: the law
    and the physics must then agree bit for bit. The shift is printed.
    """
    from swarmlift import inprocess
    good = [r for r in rows if not r.get('error')]
    rng = np.random.default_rng([spec.seed, 2**31])
    picked = [good[i] for i in sorted(rng.choice(len(good), size=min(k, len(good)),
                                                 replace=False))]
    folder = out / 'verify'
    folder.mkdir(exist_ok=True)
    bad = 0
    for row in picked:
        i = row['index']
        _, data = case_scenario(spec, i)
        scen = folder / f'case_{i}.yaml'
        scen.write_text(yaml.safe_dump(data, sort_keys=False))
        run_dir = folder / f'case_{i}'
        shutil.rmtree(run_dir, ignore_errors=True)   # an earlier verify's run of this case
        res = subprocess.run([sys.executable, '-m', 'swarmlift_bringup.launcher', str(scen),
                              '--no-record', '--quiet', '--run-dir', str(run_dir)],
                             capture_output=True, text=True)
        if res.returncode != 0:
            print(f'verify: case {i}: run_mission failed (exit {res.returncode}); see '
                  f'{run_dir}', file=sys.stderr)
            bad += 1
            continue
        done = json.loads((run_dir / 'summary.json').read_text())
        declared = failures_as_declared(done['events'])
        scheduled = data.get('failures') or []
        pairs, missed = paired(scheduled, declared)
        shifts = ', '.join(f'agent {f["agent"]} lost at {f["at"]:.2f} s (scheduled '
                           f'{s["at"]:.2f} s)' for s, f in pairs)
        same_case = dict(data, failures=declared)
        ref = inprocess.run(build(same_case, f'{spec.name}-{i}')).summary.as_dict()
        diff = [f for f in EXACT if not same_value(done['summary'][f], ref[f])]
        if missed or len(declared) != len(pairs):
            # a failure scheduled near the end can land after it: the launcher kills when it
            # hears the sim time, and a lock-step sim may fly the last ticks before that
            diff.append(f'{len(declared)} losses declared, {len(scheduled)} '
                        'scheduled; never declared: ' + (', '.join(
                            f'agent {f["agent"]} at {f["at"]:.2f} s' for f in missed) or '-'))
        bad += bool(diff)
        print(f'verify: case {i}: distributed summary ' +
              ('equals the in-process one' if not diff else f'differs in {diff}') +
              (f' (losses where the sim declared them: {shifts})' if shifts else ''),
              flush=True)
    print(f'verify: {len(picked) - bad} of {len(picked)} cases equal through the ROS system')
    return ExitCode.OK if not bad else ExitCode.FAILED


def paired(scheduled: list[dict], declared: list[dict]) -> tuple[list, list[dict]]:
    """Pair each scheduled failure with the agent's next loss declared at or after it.

    Return the (scheduled, declared) pairs and the scheduled failures left without one.
    """
    left = sorted(declared, key=lambda f: f['at'])
    pairs, missed = [], []
    for s in sorted(scheduled, key=lambda f: f['at']):
        found = next((f for f in left if f['agent'] == s['agent'] and f['at'] >= s['at']), None)
        if found is None:
            missed.append(s)
        else:
            left.remove(found)
            pairs.append((s, found))
    return pairs, missed


def failures_as_declared(events: list[dict]) -> list[dict]:
    """Return the failures the sim's events say happened, as scenario failures.

    Each loss at the sim time it was declared, with the recovery that followed it as
    restart_at.
    """
    out, open_ = [], {}
    for ev in sorted(events, key=lambda e: e['t']):
        if ev['kind'] == 1:      # SimEvent.AGENT_LOST
            open_[ev['agent']] = {'agent': ev['agent'], 'at': ev['t']}
            out.append(open_[ev['agent']])
        elif ev['kind'] == 2 and ev['agent'] in open_:  # AGENT_RECOVERED
            open_.pop(ev['agent'])['restart_at'] = ev['t']
    return sorted(out, key=lambda f: (f['agent'], f['at']))
