"""Physics engines behind one interface, chosen by name (the scenario's ``physics.engine``).

Every engine is a module ``swarmlift.engines.<name>`` with a class ``Engine(sc)``; the World,
and so the in-process runner and the sim node, step the world only through it:

    layout            swarmlift.physics.Layout of the flat state the engine keeps up to date
    multirotor        whether the agents are multirotor vehicles (the state holds R_v, w_v, T)
    initial_state()   the flat state at the mission's start (hovering, or landed)
    advance(x, u, f)  one control period with the agents' u (n, 3) N and the wind f (3,) N held,
                      x updated in place
    last_tensions     (n, t_n + 1) N at the anchors ... agents, of the last physics step
    tensions(x)       the same of any state x
    node_positions(x) (n, t_n + 2, 3) m: anchor, cable elements, agent
    vehicle_forces(x) each multirotor's thrust force (n, 3) N; None for point masses
    hover_input()     the input (n, 3) N that holds every agent at hover

The flat state is the lumped engine's own; another engine writes its state into it after every
period, so the topics, bags, trajectories, scene and summaries are the same for every engine.
Never imports rclpy.
"""

from __future__ import annotations

import importlib

ENGINES = ('lumped', 'mujoco')
DEFAULT = 'lumped'


def make(sc):
    """Return the engine that the scenario ``sc`` names, built for it."""
    if sc.engine not in ENGINES:   # the scenario checks refuse it first; a Scenario by hand
        raise ValueError(f'physics.engine: unknown engine {sc.engine!r} (known: '
                         f'{", ".join(ENGINES)})')
    return importlib.import_module(f'swarmlift.engines.{sc.engine}').Engine(sc)
