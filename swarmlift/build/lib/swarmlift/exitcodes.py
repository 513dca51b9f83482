"""Exit codes of every swarmlift command, in one place (docs/running.md lists them)."""

import enum


class ExitCode(enum.IntEnum):
    """What a command's exit status says; scripts and tests compare against these."""

    OK = 0
    PROCESS_FAILED = 1   # a process of the run failed on its own (an agent crashed)
    FAILED = 1           # other commands: refused, differences or violations found
    BAD_INPUT = 2        # refused before anything started: arguments, files, folders
    BAG_RECOVERED = 3    # completed, but a bag was never finished: a recovered copy was made
    SIM_DIED = 4         # the sim was killed or failed: no summary, the bags are kept
    WRITE_FAILED = 5     # a file of the run could not be written (disk full or read-only)
    INCOMPLETE = 6       # completed, but a bag (or a recovered copy) misses messages: said
    INTERRUPTED = 130    # Ctrl-C or SIGTERM, as a shell reports SIGINT
