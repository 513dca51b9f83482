"""Run many randomized missions of the in-process runner, spread on Dask.

    scripts/campaign SPEC.yaml [--out DIR] [--workers N | --scheduler ADDRESS] [--cases K]
                     [--resume] [--verify-distributed K]

A spec (a file, or one shipped in swarmlift_experiments/campaigns/) names a base scenario,
what varies and what counts as success::

    name: agent_failures
    base: nominal                 # a scenario file or shipped name
    seed: 1
    cases: 500
    duration: 90                  # sim s of every case (default: the scenario's)
    vary:                         # scenario keys (dotted) or the generators failures/obstacles
      mission.azimuth_deg: {uniform: [-90, 0]}
      physics.n: {choice: [5, 7, 9]}
      world.wind: {amplitude: {uniform: [0, 60]}, frequency: {grid: [0.1, 0.3, 1.0]},
                   direction: [1, -1, 0], start: 30, end: 40}
      failures: {count: {int: [1, 4]}, at: {uniform: [5, 60]}, restart_after: {uniform: [5, 20]},
                 restart_probability: 0.5}
      obstacles: {count: {int: [0, 3]}, low: [3, 3, 4], high: [12, 12, 10]}
    success:                      # every one must hold
      final_position_error: 1.0   # m at most
      final_tilt_error_deg: 5.0   # deg at most
      never_flipped: true         # the payload's body z stays above the horizon
      min_clearance: 0.5          # m at least, obstacle to payload, agents and cables
      settle_time: 120            # s at most, position and attitude

A value is fixed, or a distribution: ``{uniform: [lo, hi]}`` (lo and hi may be vectors),
``{int: [lo, hi]}`` (inclusive), ``{choice: [a, b, ...]}``, ``{grid: [a, b, ...]}``. The grids
are crossed and walked in order (case i takes combination i mod their product); everything
else is drawn from ``numpy.random.default_rng([seed, i])``, so a case is the same whatever the
worker count, the order of completion or a resume.

Each case is one row of ``DIR/results.parquet``: its index, the drawn values (``p.<key>``),
the full run summary (``s.<field>``), the verdicts (``ok.<criterion>``, ``success``) and, if it
raised, the error (a row too: a blow-up is a failed case, never a dead campaign). The spec and
the software version are written beside it (``spec.yaml``, ``version.json``), the report by
``scripts/campaign-report DIR`` (``report``). Finished rows are kept in
``DIR/rows.jsonl`` as they come: Ctrl-C keeps them and ``--resume`` skips them. A worker that
dies costs its case one retry on another worker (Dask's ``allowed-failures`` is 1); a second
death is a row with the error.

The Dask cluster runs inside the campaign's loopback-only network namespace
(swarmlift_sandbox.isolation), like everything else here: ``--scheduler`` reaches schedulers
started in it (see tests/tools/test_campaign.py), or, with SWARMLIFT_NETWORK=1, a real cluster.

The modules: ``spec`` (the spec and the cases it draws), ``case`` (one case, run and judged),
``runner`` (the cases on Dask), ``journal`` (rows, Parquet, version), ``verify`` (cases flown
again as distributed missions), ``report`` (rates and plots from the rows), ``cli``.
"""

from swarmlift_experiments.campaign.case import DIE_ON, run_case
from swarmlift_experiments.campaign.journal import Journal
from swarmlift_experiments.campaign.spec import Spec, SpecError, case_scenario, draws, load_spec

__all__ = ['DIE_ON', 'Journal', 'Spec', 'SpecError', 'case_scenario', 'draws', 'load_spec',
           'run_case']
