"""Publish what observers watch, and write the run's files.

Publish what observers watch: /clock, /payload/state, the 3D scene, /sim/events,
/diagnostics; and write the run's files.
"""

from __future__ import annotations

import contextlib
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rosgraph_msgs.msg import Clock

from payload_msgs.msg import SimEvent
from swarmlift import files, metrics, trajectory
from swarmlift.files import json_text
from swarmlift_ros import convert, diagnostics, wire


class ObserversMixin:
    """The sim's observer topics and output files, off the tick's critical path."""

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.pacing.heard(diagnostics.recorder_progress(msg), time.monotonic())

    # --- events and outputs ---------------------------------------------------------------
    def _event(self, kind: int, agent_id: int, detail: str, count: int = 1,
               rtf: float = 0.0) -> None:
        ev = SimEvent(kind=kind, agent_id=agent_id, detail=detail, count=count,
                      real_time_factor=rtf)
        ev.header.stamp = convert.to_time(self.world.t)
        ev.header.frame_id = convert.FRAME
        self.pub_events.publish(ev)
        if kind != SimEvent.COMMAND_REJECTED:
            record = {'t': self.world.t, 'kind': int(kind), 'agent': agent_id, 'detail': detail}
            self.events.append(record)
            if self.events_file is not None:  # as it happens: what a kill of the sim leaves
                try:
                    self.events_file.write(json_text(record) + '\n')
                except OSError as exc:
                    if not files.disk_fault(exc):
                        raise
                    self._refused(self.events_file.name, exc)
                    self.close_files()
            self.get_logger().info(f't = {self.world.t:.2f} s: {detail}')

    def _publish_world(self) -> None:
        w = self.world
        st = w.view
        if w.tick % self.clock_every == 0:
            self.pub_clock.publish(Clock(clock=convert.to_time(w.t)))
        # observer topics are built only when someone listens (the recorder always does;
        # the graph is asked once a sim second)
        if w.tick % self.listeners_every == 0 or self._listeners is None:
            self._listeners = (self.pub_payload.get_subscription_count(),
                               self.pub_markers.get_subscription_count(),
                               self.pub_transform.get_subscription_count())
        if w.tick % self.payload_every == 0 and self._listeners[0]:
            self.pub_payload.publish(wire.encode_payload_state(
                w.tick, w.t, st.r_P, st.v_P, st.R, st.w, w.tensions[:, 0], st.s.reshape(-1, 3),
                self.sc.mission, None if st.R_v is None else (st.R_v, st.thrust)))
        if self.marker_every and w.tick % self.marker_every == 0:
            if self._listeners[1]:
                self.pub_markers.publish(self.scene.frame(
                    w.t, w.model.node_positions(w.x), st.r_P, st.R, w.lost, w.tensions,
                    w.applied, self.centres, w.thrust_forces()))
            if self._listeners[2]:   # the frame a 3D view follows, at the scene's stamps
                self.pub_transform.publish(convert.payload_transform(w.t, st.r_P, st.R))
        if w.tick % self.diag_every == 0:
            self._publish_diagnostics()

    def _publish_diagnostics(self) -> None:
        w = self.world
        wall = time.monotonic() - self.wall0
        rtf = w.t / wall if wall > 0 else 0.0
        err = float(np.linalg.norm(w.view.r_P - self.sc.mission.goal))
        live = int(w.n - w.lost.sum())
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK if live == w.n else DiagnosticStatus.WARN,
            name=diagnostics.SIM_STATUS, hardware_id='swarmlift',
            message=f't = {w.t:.2f} s, payload error {err:.2f} m, agents live {live}/{w.n}')
        status.values = [KeyValue(key=k, value=v) for k, v in (
            (diagnostics.SIM_TIME, repr(w.t)), (diagnostics.REAL_TIME_FACTOR, repr(rtf)),
            (diagnostics.PAYLOAD_ERROR, repr(err)), (diagnostics.AGENTS_LIVE, str(live)),
            (diagnostics.SWARM_SIZE, str(w.n)),
            (diagnostics.COMMANDS_REJECTED, str(self.rejections.total)))]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = convert.to_time(w.t)
        self.pub_diag.publish(msg)

    def _refused(self, path, exc: OSError) -> None:
        """Say once that the disk refused an output; the run goes on without it."""
        if self.write_fault is None:
            self.write_fault = files.fault_message(path, exc)
            self.get_logger().error(self.write_fault)

    def _write_outputs(self, traj: dict, summary: metrics.Summary) -> None:
        """Write trajectory.npz and summary.json, never half written.

        A file the disk refuses is not left half written (``write_fault`` says which).
        """
        run_dir = self.cfg.run_dir
        if run_dir is None:
            return
        text = json_text({'summary': summary.as_dict(), 'events': self.events,
                           'rejected_by_reason': self.rejections.by_reason,
                           'late_answers': self.late_answers}, indent=1)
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
