"""Run missions under random faults, and check the invariants after each one.

    scripts/chaos [--runs N] [--seed S | --seeds S ...] [--duration D] [--max-speed X]
                  [--load] [--out DIR]

Run i (seed S + i) starts ``scripts/run_mission`` in a network and mount namespace of its own
and, at random sim times drawn from its seed, SIGKILLs agents (and starts some again through
the launcher), SIGSTOPs agents for a moment shorter or much longer than the loss timeout
(then SIGCONT), SIGKILLs the recorder and starts it again; at the end it lets the mission
complete, or sends the launcher Ctrl-C, or SIGKILLs it. A restarted recorder gets the
launcher's ``RECORDER_CATCHUP`` to reach the sim before the next fault or the ending (as a
Ctrl-C gives it): a bag that never received the sim has no tick to summarize, and one that
has not reached it by then is a violation. With ``--load`` two busy loops run in
this process's session during every mission. Faults are aimed only at agents that fly (never
at one starting up), and never leave fewer than four flying.

After each run it checks:
- bounded: the launcher ends within its time, with the exit code its ending calls for;
- nothing left: no process of the run (this process is their subreaper, so orphans stay
  visible), and no process in the run's network or mount namespace; with the mount namespace
  goes its ``/dev/shm``, and this process's own ``/dev/shm`` gained nothing;
- bags: every bag is finished, or recoverable (``swarmlift_bags.recovery.recover``) and then
  summarizable (``swarmlift_bags.summary``), and so is every finished one;
- the record: for every agent, the sim's lost and recovered events (``events.jsonl``) hold
  the ones the faults done call for, in order. Anything else must be a stall: a lost event
  followed at once by a recovered one, an agent silent for more than the loss timeout with no
  fault of ours (a busy machine does that, and the sim is right to say so); stalls are counted
  and reported apart, anything else is a violation.

Prints one line per run and the totals, writes ``chaos.json`` in ``--out``; exit 1 if any
invariant was violated. The processes it signals are the ones of its own runs, by PID.

The modules: ``plan`` (the faults of a run from its seed), ``drive`` (one run, its faults
injected), ``check`` (the invariants), ``cli``.
"""
