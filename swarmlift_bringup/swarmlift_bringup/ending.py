"""End a mission: stop its processes in order, check and recover its bags, and report."""

from __future__ import annotations

import contextlib
import json

from swarmlift import files
from swarmlift.exitcodes import ExitCode
from swarmlift.metrics import summary_lines
from swarmlift_bags import coverage
from swarmlift_bags.bag import NotABag, custom_data, is_finished
from swarmlift_bags.recovery import recover, report_lines
from swarmlift_bringup.processes import DISCOVERY_SERVER, RECORDER, RECORDER_STOP, describe_exit


class EndingMixin:
    """The supervisor's end: what ends a run, the processes stopped, the bags checked, a report."""

    def _ending(self) -> ExitCode | None:
        """Return the exit code if a write failed, the sim ended or an agent crashed."""
        self.fault = self.fault or self._child_fault() or self._space_fault()
        if self.fault:
            self.say(f'{self.fault}: stopping every process at t = {self.sim_time:.2f} s')
            return ExitCode.WRITE_FAILED
        sim = self.procs.children['sim']
        if not sim.alive():
            return ExitCode.OK if sim.popen.returncode == 0 else ExitCode.SIM_DIED
        crashed = self._crashed_agent()
        if crashed:
            child = self.procs.children[crashed]
            rc = child.popen.returncode
            how = describe_exit(rc) + (' from outside (not the scenario, not scripts/'
                                       'kill_agent: the OOM killer?)' if rc < 0 else '')
            self.say(f'{crashed} (pid {child.pid}) ended: {how}, at about t = '
                     f'{self.sim_time:.2f} s; see {self.run_folder.log(crashed)}: stopping '
                     'every process')
            self.failed = {'name': crashed, 'pid': child.pid, 'how': describe_exit(rc),
                           'returncode': rc, 'outside': rc < 0, 'sim_time': self.sim_time}
            return ExitCode.PROCESS_FAILED
        return None

    def _crashed_agent(self) -> str | None:
        """Return the agent that failed: ended with an error, or killed from outside; or None.

        A kill the scenario schedules, or that scripts/kill_agent (or the chaos driver) notes
        in the run folder first, is a loss the mission flies on with; any other signal that
        ends an agent (the OOM killer, another user's kill) is a failure of the run.
        """
        noted = None
        for name, c in self.procs.children.items():
            if not name.startswith('agent_') or c.alive() or name in self.killed_by_us:
                continue
            if c.popen.returncode != 0:
                noted = self.run_folder.noted_kills() if noted is None else noted
                if (name, c.pid) not in noted:
                    return name
        return None

    def _stop_all(self) -> None:
        # the recorder last, so that it takes everything the others sent
        # (and the discovery server after it, which every participant may still ask)
        self.procs.stop_many([m for m in self.procs.children
                              if m not in (RECORDER, DISCOVERY_SERVER)])
        if RECORDER in self.procs.children:  # it drains what is queued, then finishes the bag
            self.procs.stop(RECORDER, timeout=RECORDER_STOP)
        self.procs.stop_all()
        # pids.json and status.json say that nothing runs any more, even on a full disk (in
        # place); a read-only one keeps the last: kill_agent and start_agent check the launcher
        run = self.run_folder
        for path, write, data in (
                (run / 'pids.json', run.write_pids, {}),
                (run / 'status.json', run.write_status, {
                    'sim_time': self.sim_time, 'agents_live': 0, 'recorder': None,
                    'ended': True, 'failed': self.failed})):
            if path.parent.exists() and not self._guarded(path, write, data):
                self.say(f'could not update {path.name}: {self.fault}')

    # --- what the user is told at the end ------------------------------------------------------
    def _report(self, code: ExitCode) -> int:
        run = self.run_folder
        if code == ExitCode.SIM_DIED:
            rc = self.procs.children['sim'].popen.returncode
            self.say(f'the sim died ({describe_exit(rc)}) at about t = {self.sim_time:.2f} s: '
                     f"no trajectory and no summary. Kept: the sim's events in {run.events}, "
                     f'the logs in {run.path} (see {run.log("sim")})')
        if code == ExitCode.WRITE_FAILED:
            self.say(f'stopped: {self.fault}. Kept: what each process wrote before, in '
                     f'{run.path}; free some space (or give --run-dir on another disk) and run '
                     'again')
        bags_ok, readable = self._check_bags()
        if code == ExitCode.WRITE_FAILED and run.bag(0).exists():
            self.say(f'scripts/summary {run.bag(0)} reads the mission as far as the bag goes')
        gaps = self._missing(readable, code == ExitCode.OK)
        if code != ExitCode.OK:
            return int(code)
        data = self._summary()
        if data is None:
            self.say(f'the sim ended without writing {run.summary}; see {run.log("sim")}')
            return int(ExitCode.SIM_DIED)
        print(f'--- run summary: {self.sc.name} (distributed, {self.n} agent processes) ---')
        for line in summary_lines(data):
            print(line)
        if gaps:
            print(f'bags: {coverage.describe(gaps)}')
        print(f'run folder: {run.path}')
        if gaps:
            return int(ExitCode.INCOMPLETE)
        return int(ExitCode.OK if bags_ok else ExitCode.BAG_RECOVERED)

    def _missing(self, bags: list, completed: bool) -> list[coverage.Gap]:
        """Say what the run's bags miss, together, of the topics sent every period.

        Said in one line and in status.json; [] when nothing is missing, or nothing recorded.
        A completed mission's bags must reach its last tick; an interrupted one's only hold
        no holes.
        """
        held = []
        for bag in bags:
            try:
                found = coverage.read_coverage(custom_data(bag))
            except (OSError, ValueError):
                found = None
            if found is not None:
                held.append(found)
        if not held:
            return []
        end = self.sc.ticks_in(self.duration) * self.sc.control_period if completed else None
        gaps = coverage.missing(held, end)
        status = self.run_folder.status()
        status['missing'] = coverage.as_json(gaps)
        if self.run_folder.path.exists() and not self._guarded(
                self.run_folder / 'status.json', self.run_folder.write_status, status):
            self.say(f'could not update status.json: {self.fault}')
        if gaps:
            self.say(coverage.describe(gaps))
        return gaps

    def _summary(self) -> dict | None:
        try:
            return json.loads(self.run_folder.summary.read_text())
        except (OSError, ValueError):
            return None

    def _check_bags(self) -> tuple[bool, list]:
        """Say what each bag of the run is, recover the unfinished; return what can be read.

        (whether every bag was finished by its recorder, the finished bags and recovered
        copies).
        """
        all_finished = True
        readable = []
        for bag in self.run_folder.bags():
            # the reserve of a recorder that was killed: every recorder has ended by now
            with contextlib.suppress(OSError):
                files.reserve_path(bag).unlink(missing_ok=True)
            if is_finished(bag):
                print(f'bag: {bag}')
                readable.append(bag)
                continue
            all_finished = False
            fixed = bag.with_name(bag.stem + '.recovered.mcap')
            room = files.copy_room(bag, bag.parent)
            if room:   # a copy on a full disk would fail half way, and take the last space
                print(f'bag: {bag} was never finished, and there is no room to recover it here '
                      f'({room}); it is kept as it is: scripts/recover {bag} OUT, with OUT on a '
                      'disk with room, makes the finished copy')
                continue
            try:
                # the first recorder's bag, recovered, is the folder's (metadata.yaml)
                found = recover(bag, fixed, folder_metadata=bag == self.run_folder.bag(0))
            except NotABag as exc:   # an empty file: killed before its first write
                print(f'bag: {exc}; nothing to recover')
                continue
            except OSError as exc:
                if not files.disk_fault(exc):
                    raise
                with contextlib.suppress(OSError):
                    fixed.unlink(missing_ok=True)
                print(f'bag: {bag} was never finished; its recovery failed '
                      f'({files.fault_message(fixed, exc)}); it is kept as it is: '
                      f'scripts/recover {bag} OUT, with OUT on a disk with room')
                continue
            print(f'bag: {bag} was never finished (its recorder was stopped); recovered '
                  f'{found.total} messages into {fixed}')
            for line in report_lines(found):
                print(f'bag: {bag.name}: {line}')
            readable.append(fixed)
        return all_finished, readable
