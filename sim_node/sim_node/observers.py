"""Publish what observers watch, and write the run's files.

What observers watch: /clock, /payload/state, the 3D scene (/swarm/markers, /payload/transform),
/sim/events and /diagnostics, off the tick's critical path; and the run folder's files: the
events as they happen (events.jsonl), trajectory.npz and summary.json at the end. A file the
disk refuses is said once (``write_fault``) and the run goes on without it.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import TransformStamped
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from payload_msgs.msg import PayloadState, SimEvent
from swarmlift import files, metrics, trajectory
from swarmlift.files import json_text
from swarmlift_ros import convert, diagnostics, qos, wire


class Observers:
    """The sim's observer topics and output files."""

    def __init__(self, node, sc, cfg, world, scene) -> None:
        self._log = node.get_logger()
        self.sc, self.cfg, self.world, self.scene = sc, cfg, world, scene
        self.clock = node.create_publisher(Clock, '/clock', qos.CLOCK)
        self.payload = node.create_publisher(PayloadState, '/payload/state', qos.OBSERVER)
        self.markers = node.create_publisher(MarkerArray, '/swarm/markers', qos.OBSERVER)
        self.transform = node.create_publisher(TransformStamped, '/payload/transform',
                                               qos.OBSERVER)
        self.events_pub = node.create_publisher(SimEvent, '/sim/events', qos.EVENTS)
        self.diagnostics = node.create_publisher(DiagnosticArray, '/diagnostics', qos.EVENTS)
        self.marker_every = 0 if cfg.marker_rate <= 0 else sc.every(cfg.marker_rate)
        self.clock_every = sc.every(cfg.clock_rate)
        self.payload_every = sc.every(cfg.payload_rate)
        self.diag_every = sc.every(cfg.diagnostics_rate)
        self.listeners_every = sc.every(1.0)            # ticks between two looks
        self._listeners: tuple[int, int, int] | None = None  # payload, markers, transform
        self.wall0 = time.monotonic()   # the mission's start, for the real-time factor
        # what the payload's distance and commanded angles are of: the mission, as the run's
        # goals have moved it (sim_node.goalboard)
        self.mission = sc.mission
        self.events: list[dict] = []
        self.write_fault: str | None = None   # the first output the disk refused
        self._events_file = None
        if cfg.run_dir is not None:
            try:
                cfg.run_dir.mkdir(parents=True, exist_ok=True)
                self._events_file = open(cfg.run_dir / 'events.jsonl', 'w', buffering=1)
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                self._refused(cfg.run_dir / 'events.jsonl', exc)

    @property
    def writers(self) -> list:
        """Return every publisher of the observer topics."""
        return [self.clock, self.payload, self.markers, self.transform, self.events_pub,
                self.diagnostics]

    # --- events ---------------------------------------------------------------------------
    def event(self, kind: int, agent_id: int, detail: str, count: int = 1,
              rtf: float = 0.0) -> None:
        """Say an event on /sim/events; keep it, and write it to events.jsonl at once.

        Rejection reports go out on the topic only: their count is in the summary.
        """
        t = self.world.t
        ev = SimEvent(kind=kind, agent_id=agent_id, detail=detail, count=count,
                      real_time_factor=rtf)
        ev.header.stamp = convert.to_time(t)
        ev.header.frame_id = convert.FRAME
        self.events_pub.publish(ev)
        if kind == SimEvent.COMMAND_REJECTED:
            return
        record = {'t': t, 'kind': int(kind), 'agent': agent_id, 'detail': detail}
        self.events.append(record)
        if self._events_file is not None:  # as it happens: what a kill of the sim leaves
            try:
                self._events_file.write(json_text(record) + '\n')
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                self._refused(self._events_file.name, exc)
                self.close_files()
        self._log.info(f't = {t:.2f} s: {detail}')

    # --- the observer topics --------------------------------------------------------------
    def publish_world(self, centres: np.ndarray, rejected: int) -> None:
        """Publish what is due at this tick: clock, payload state, scene, diagnostics.

        ``centres``: each agent's p(t) as it last said it; ``rejected``: the commands rejected
        so far. Observer topics are built only when someone listens (the recorder always
        does; the graph is asked once a sim second).
        """
        w = self.world
        st = w.view
        if w.tick % self.clock_every == 0:
            self.clock.publish(Clock(clock=convert.to_time(w.t)))
        if w.tick % self.listeners_every == 0 or self._listeners is None:
            self._listeners = (self.payload.get_subscription_count(),
                               self.markers.get_subscription_count(),
                               self.transform.get_subscription_count())
        if w.tick % self.payload_every == 0 and self._listeners[0]:
            self.payload.publish(wire.encode_payload_state(
                w.tick, w.t, st.r_P, st.v_P, st.R, st.w, w.tensions[:, 0], st.s.reshape(-1, 3),
                self.mission, None if st.R_v is None else (st.R_v, st.thrust)))
        if self.marker_every and w.tick % self.marker_every == 0:
            if self._listeners[1]:
                self.markers.publish(self.scene.frame(
                    w.t, w.engine.node_positions(w.x), st.r_P, st.R, w.lost, w.tensions,
                    w.applied, centres, w.thrust_forces()))
            if self._listeners[2]:   # the frame a 3D view follows, at the scene's stamps
                self.transform.publish(convert.payload_transform(w.t, st.r_P, st.R))
        if w.tick % self.diag_every == 0:
            self._publish_diagnostics(rejected)

    def _publish_diagnostics(self, rejected: int) -> None:
        w = self.world
        wall = time.monotonic() - self.wall0
        rtf = w.t / wall if wall > 0 else 0.0
        err = float(np.linalg.norm(w.view.r_P - self.mission.target))
        live = int(w.n - w.lost.sum())
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if live == w.n else DiagnosticStatus.WARN,
            name=diagnostics.SIM_STATUS, hardware_id='swarmlift',
            message=f't = {w.t:.2f} s, payload error {err:.2f} m, agents live {live}/{w.n}')
        status.values = [KeyValue(key=k, value=v) for k, v in (
            (diagnostics.SIM_TIME, repr(w.t)), (diagnostics.REAL_TIME_FACTOR, repr(rtf)),
            (diagnostics.PAYLOAD_ERROR, repr(err)), (diagnostics.AGENTS_LIVE, str(live)),
            (diagnostics.SWARM_SIZE, str(w.n)),
            (diagnostics.COMMANDS_REJECTED, str(rejected)))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = convert.to_time(w.t)
        self.diagnostics.publish(msg)

    # --- the run's files ------------------------------------------------------------------
    def _refused(self, path, exc: OSError) -> None:
        """Say once that the disk refused an output; the run goes on without it."""
        if self.write_fault is None:
            self.write_fault = files.fault_message(path, exc)
            self._log.error(self.write_fault)

    def write_outputs(self, traj: dict, summary: metrics.Summary, extra: dict) -> None:
        """Write trajectory.npz and summary.json (with ``extra``), never half written.

        A file the disk refuses is not left half written (``write_fault`` says which).
        """
        run_dir = self.cfg.run_dir
        if run_dir is None:
            return
        text = json_text({'summary': summary.as_dict(), 'events': self.events, **extra},
                         indent=1)
        for path, write in ((run_dir / 'trajectory.npz',
                             lambda p: trajectory.save(p, traj, self.sc)),
                            (run_dir / 'summary.json', lambda p: files.write_atomic(p, text))):
            try:
                write(path)
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                self._refused(path, exc)
                with contextlib.suppress(OSError):
                    path.unlink(missing_ok=True)
                return

    def close_files(self) -> None:
        """Close the events file, flushing what the disk takes."""
        if self._events_file is not None:
            events, self._events_file = self._events_file, None
            with contextlib.suppress(OSError):   # a line the disk refused: said already
                events.close()
