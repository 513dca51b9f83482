"""The /diagnostics statuses that several nodes share: their names and keys, in one place.

- the sim's status (``SIM_STATUS``), once a sim second: sim time, real-time factor, payload
  error, agents live, commands rejected; read by the launcher's progress line;
- each recorder's status (name ``RECORDER_PREFIX`` + pid and bag), ten times a second: how far
  its bag reaches (``RECORDED_UNTIL``, sim s); read by the lock-step sim (back-pressure).
"""

from __future__ import annotations

SIM_STATUS = 'sim_node: swarm'
SIM_TIME = 'sim_time'
REAL_TIME_FACTOR = 'real_time_factor'
PAYLOAD_ERROR = 'payload_position_error'
AGENTS_LIVE = 'agents_live'
SWARM_SIZE = 'swarm_size'
COMMANDS_REJECTED = 'commands_rejected'

RECORDER_PREFIX = 'recorder '
RECORDED_UNTIL = 'recorded_until'
MESSAGES = 'messages'


def values(status) -> dict[str, str]:
    """{key: value} of a diagnostic_msgs/DiagnosticStatus."""
    return {kv.key: kv.value for kv in status.values}


def sim_status(msg) -> dict[str, str] | None:
    """Return the sim's values in a DiagnosticArray, or None when it holds no sim status."""
    for status in msg.status:
        if status.name == SIM_STATUS:
            return values(status)
    return None


def recorder_pid(name: str) -> int | None:
    """Return the pid in a recorder's status name, or None."""
    head = name[len(RECORDER_PREFIX):].split(':', 1)[0] if name.startswith(RECORDER_PREFIX) \
        else ''
    return int(head) if head.isdigit() else None


def recorder_progress(msg) -> dict[str, float]:
    """Return {recorder status name: sim time its bag reaches} of a DiagnosticArray."""
    out = {}
    for status in msg.status:
        if status.name.startswith(RECORDER_PREFIX):
            reach = values(status).get(RECORDED_UNTIL)
            if reach is not None:
                out[status.name] = float(reach)
    return out
