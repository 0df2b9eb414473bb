"""The board tab: connect to the simulated Uno or a serial port, arm, send the chosen run's
motion, STOP, live telemetry, and the board session's recording.

Every blocking call to the board runs in a thread worker (`esaco_tui.data.board_session`, plain
code); the workers post messages and only the handlers here change the tab. A run is sent only
when it succeeded, has a motion for the board, and was verified in the cell the board is bound
to as it is now (`esaco_tui.data.runs.send_refusal` says why not, in one line). The board is
bound to the cell shown when it is connected or armed; `v` re-verifies a stale run in the cell
shown (the approach planned from where the board stands) and sends it only if that passes.

While a board is connected the app's own thread runs at the link's priority
(`hil.link.realtime_thread`): at a normal priority on a busy machine it sat descheduled behind
the link's real-time threads for up to 0.66 s during a send (a frozen screen, F9 handled late;
scripts/bench_board_tab.py), and one descheduled while holding the GIL stalls those threads too.

STOP is written on the app's thread at once (three bytes, no wait): the panel says STOPPED at
the same moment, and the next STATUS confirms it.
"""

from __future__ import annotations

import functools
import time

import numpy as np
from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.widgets import Button
from textual.worker import get_current_worker

from esaco_tui.data import recording
from esaco_tui.data.board_session import BoardSession, BoardSessionError
from esaco_tui.data.planning import PlannerRaised, PlanningError
from esaco_tui.data.runs import Run, describe, refusal, samples_deg, send_refusal
from esaco_tui.messages import BoardEvent, Recorded, SendProgressed, TelemetryRead
from esaco_tui.tabs import while_shown
from esaco_tui.widgets.board_panel import BoardPanel

TELEMETRY_PERIOD_S = 0.1
GRIPPER_DEG = 45.0  # the gripper's angle while a motion runs (the plans do not move it)
LOST_AFTER = 3  # telemetry failures in a row that mean the board is gone


class BoardTab(Vertical):
    """Keys (the app routes them here while the board tab is shown, wherever the focus is):
    c connect, a arm, s send, v re-verify and send, r refresh ports."""

    BINDINGS = [
        Binding("c", "connect", "Connect"),
        Binding("a", "arm", "Arm"),
        Binding("s", "send", "Send"),
        Binding("v", "reverify", "Re-verify+send"),
        Binding("r", "refresh_ports", "Refresh ports"),
    ]

    def __init__(self, target: str = "sim", session: BoardSession | None = None, **kw) -> None:
        super().__init__(**kw)
        self.initial_target = target
        self.session = session or BoardSession()
        self.chosen: Run | None = None  # the run the send button sends
        self.telemetry = None
        self.telemetry_count = 0
        self.stopped = False
        self.record_folder: str | None = None
        self.send_start: tuple[int, int] | None = None  # board (executed, queued) at the send
        self._priority = None  # hil.link.realtime_thread entered while a board is connected

    @property
    def recording(self) -> recording.BoardRecording | None:
        """The board session's recording: the session holds it, so that every way out of the
        app (BoardSession.shutdown) closes it complete."""
        return self.session.recording

    @recording.setter
    def recording(self, rec) -> None:
        self.session.recording = rec

    def compose(self) -> ComposeResult:
        yield BoardPanel(id="board-panel")

    @property
    def panel(self) -> BoardPanel:
        return self.query_one(BoardPanel)

    def on_mount(self) -> None:
        if self.initial_target != "sim":
            self.panel.refresh_targets()

    def on_unmount(self) -> None:
        self.app.workers.cancel_group(self.app, "telemetry")
        self.session.shutdown("the app closed")
        self._app_thread_priority(False)

    def _app_thread_priority(self, raised: bool) -> None:
        """The app's thread at the link's priority while a board is connected (main thread)."""
        from hil.link import realtime_thread

        if raised and self._priority is None:
            self._priority = realtime_thread()
            self._priority.__enter__()
        elif not raised and self._priority is not None:
            rt, self._priority = self._priority, None
            rt.__exit__(None, None, None)

    def _work(self, fn, *args, group: str, exclusive: bool = True) -> None:
        self.app.run_worker(
            functools.partial(fn, *args),
            name=fn.__name__.strip("_").replace("_", " "),
            group=group,
            exclusive=exclusive,
            thread=True,
            exit_on_error=False,
        )

    def _log(self, text: str, error: bool = False, warning: bool = False) -> None:
        stamp = time.strftime("%H:%M:%S")
        self.panel.log(f"{stamp} {'ERROR ' if error else ''}{text}")
        if self.recording is not None:
            try:
                level = "ERROR" if error else ("WARN" if warning else "INFO")
                self.recording.event(text, level)
            except recording.RecordingUnavailable as e:
                self._recording_lost(f"recording failed: {e}")
        if error:
            self.notify(text, title="board", severity="error", timeout=8)

    # -- the chosen run -------------------------------------------------------------------------

    def choose(self, run: Run | None) -> None:
        """The run the send button sends from now on (shown again when the cell changes)."""
        self.chosen = run
        if run is None:
            return
        why = refusal(run) or send_refusal(run, self.app.cell, self.session.cell or self.app.cell)
        self.panel.show_trajectory(f"trajectory: {why or describe(run)}")

    def cell_changed(self) -> None:
        """The scenario shown changed: the chosen run may be stale now."""
        self.choose(self.chosen)
        self._show_binding()

    def _show_binding(self) -> None:
        cell, now = self.session.cell, self.app.cell
        if not self.session.connected or cell is None:
            text = "cell: the board is bound to the cell shown when it is connected or armed"
        elif cell == now:
            text = f"cell: the board stands in {cell.label}, the cell shown"
        else:
            shown = now.label if now is not None else "a scenario with problems"
            text = f"cell: the board stands in {cell.label}; the app shows {shown}: Arm binds it"
        self.panel.show_cell(text, cell is not None and cell != now)

    # -- connect, disconnect, telemetry ---------------------------------------------------------

    @on(Button.Pressed, "#connect")
    def action_connect(self) -> None:
        self.connect()

    def connect(self, target: str | None = None) -> None:
        """Connect to `target` (default: the one chosen in the tab)."""
        if self.session.connected:
            self.notify(f"already connected to {self.session.target} (disconnect first)")
            return
        target = target or self.panel.target
        self.panel.set_connected(False, busy=True)
        self._log(f"connecting to {target}…")
        self._work(self._connect, target, self.app.cell, group="board-connect")

    def _connect(self, target: str, cell) -> None:  # a thread worker
        try:
            hello = self.session.connect(target)
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True, connected=False))
            return
        self.session.cell = cell  # the cell shown when the operator connected
        self.post_message(
            BoardEvent(f"connected to {target}", connected=True, hello=hello, stopped=False)
        )

    @on(Button.Pressed, "#disconnect")
    def action_disconnect(self) -> None:
        self.app.workers.cancel_group(self.app, "telemetry")
        self._work(self._disconnect, group="board-connect")

    def _disconnect(self) -> None:  # a thread worker
        self.session.close()
        self.post_message(BoardEvent("disconnected", connected=False))

    def _poll_telemetry(self) -> None:  # a thread worker
        """A STATUS every TELEMETRY_PERIOD_S (also the link's keep-alive). LOST_AFTER failures
        in a row mean the board is gone: say so once and disconnect."""
        worker = get_current_worker()
        failures = 0
        while not worker.is_cancelled and self.session.connected:
            try:
                tm = self.session.poll()
            except BoardSessionError as e:
                if worker.is_cancelled or not self.session.connected:
                    break
                failures += 1
                if failures >= LOST_AFTER:
                    self.session.close()
                    self.post_message(
                        BoardEvent(
                            f"{e}; the board is lost: disconnected", error=True, connected=False
                        )
                    )
                    break
                time.sleep(0.2)
                continue
            failures = 0
            self.post_message(TelemetryRead(tm))
            rec = self.session.recording
            if rec is not None:
                try:
                    rec.status(tm)
                except recording.RecordingUnavailable as e:
                    self.post_message(Recorded(error=f"recording failed: {e}", board_lost=True))
            time.sleep(TELEMETRY_PERIOD_S)

    @on(BoardEvent)
    @while_shown
    def _board_event(self, m: BoardEvent) -> None:
        if m.send_failed and self.stopped:  # a send that STOP interrupted: as asked
            self._log(f"{m.text} (after STOP)")
        else:
            self._log(m.text, m.error)
        panel = self.panel
        if m.stopped is not None:
            self.stopped = m.stopped
        if m.rebound:
            self._show_binding()
            self.choose(self.chosen)
        if m.connected is not None:
            panel.set_connected(m.connected)
            self._app_thread_priority(m.connected)
            if m.connected:
                self._open_recording()
                self._work(self._poll_telemetry, group="telemetry")
            else:
                self.app.workers.cancel_group(self.app, "telemetry")
                self._close_recording()
                panel.show_hello("not connected")
                self.telemetry = None
                self.send_start = None
                panel.clear_telemetry()  # nothing read from a board that is gone stays shown
            self._show_binding()
        if m.hello is not None:
            from hil.link import describe_reset

            h = m.hello
            where = self.session.target or "?"
            if self.session.rig is not None:
                where = f"simulated Uno on {self.session.rig.port}"
            panel.show_hello(
                f"HELLO from {where}: protocol {h.version}, build {h.build_id:08x}, "
                f"reset {describe_reset(h.reset_cause)}, queue {h.queue_depth} segments, "
                f"window {h.rx_window}, limits crc {h.limits_crc:04x}, {h.n_joints} channels"
            )

    @on(TelemetryRead)
    @while_shown
    def _telemetry(self, m: TelemetryRead) -> None:
        from hil.board import LIMITS

        if not self.session.connected:
            return  # read before a disconnect: the board is gone
        self.telemetry = m.telemetry
        self.telemetry_count += 1
        self.panel.show_telemetry(m.telemetry, LIMITS, self.send_start)

    # -- arm, send, STOP ------------------------------------------------------------------------

    @on(Button.Pressed, "#arm")
    def action_arm(self) -> None:
        if not self.session.connected:
            self.notify("connect a board first", severity="warning")
            return
        self._work(self._arm, self._home_deg(), self.app.cell, group="board-cmd")

    def _home_deg(self) -> np.ndarray:
        """Where Arm puts the arm: the chosen run's motion start (its arm's home), else all 0."""
        if self.chosen is not None and self.chosen.motion is not None:
            return samples_deg(self.chosen.motion)[1][0]
        return np.zeros(6)

    def _arm(self, home_deg: np.ndarray, cell) -> None:  # a thread worker
        # Where the board knows its pose (armed before, stopped part-way), an ARM elsewhere would
        # ramp there in a straight line no check has passed: arm where it stands instead; a send
        # then plans and verifies the approach from there.
        from hil.board import ramps_to

        try:
            pose = self.session.known_pose()
            at = home_deg if pose is None or not ramps_to(pose, home_deg) else pose
            self.session.arm(at, GRIPPER_DEG)
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True))
            return
        self.session.cell = cell  # the operator armed in the cell shown
        where = ", ".join(f"{v:.0f}" for v in at)
        said = "at home" if at is home_deg else "where it stands"
        named = f" in cell {cell.label}" if cell is not None else ""
        self.post_message(
            BoardEvent(
                f"armed {said} ({where}°, gripper {GRIPPER_DEG:.0f}°){named}",
                stopped=False,
                rebound=True,
            )
        )

    @on(Button.Pressed, "#send")
    def action_send(self) -> None:
        if self.chosen is None:
            self.notify("select a result (runs tab) to send its trajectory", severity="warning")
            return
        why = refusal(self.chosen)
        if why is not None:  # checked before anything else: it is never sent, to any board
            self._log(why, error=True)
            return
        if not self._can_send():
            return
        why = send_refusal(self.chosen, self.app.cell, self.session.cell)
        if why is not None:  # verified in another cell than the board's, as it is now
            self._log(why, error=True)
            return
        self._log(f"sending {describe(self.chosen)}")
        self._start_send()
        self._work(self._send, self.chosen, group="board-send")

    def _can_send(self) -> bool:
        if not self.session.connected:
            self.notify("connect a board first", severity="warning")
            return False
        if any(w.group == "board-send" and w.is_running for w in self.app.workers):
            self.notify("a trajectory is still being sent (f9 stops the board)", severity="warning")
            return False
        tm = self.telemetry
        if tm is not None and not tm.pose_known:
            self._log("not sent: the board is not armed (Arm first)", error=True)
            return False
        return True

    def _start_send(self) -> None:
        tm = self.telemetry
        self.send_start = None if tm is None else (tm.segments_executed, tm.segments_queued)
        self.panel.start_send()

    def action_reverify(self) -> None:
        """Re-verify the chosen (stale) run's trajectory in the cell shown, and send it if it
        passes: the approach is planned from where the board stands, every sample checked in
        this cell (core.pipeline.motion_for), as any motion is."""
        run = self.chosen
        if run is None:
            self.notify("select a result (runs tab) to re-verify it", severity="warning")
            return
        if not run.result.success or getattr(run.result, "trajectory", None) is None:
            self._log(refusal(run) or f"not sent: {run.label} has no trajectory", error=True)
            return
        if not self._can_send():
            return
        now, board = self.app.cell, self.session.cell
        scenario = self.app.shown_scenario()
        if now is None or scenario is None:
            self._log("not sent: the scenario shown has problems (fix them first)", error=True)
            return
        if board != now:
            was = board.label if board is not None else "no cell"
            self._log(
                f"not sent: the board was armed in cell {was}, the app shows {now.label} "
                "(Arm binds the board to the cell shown)",
                error=True,
            )
            return
        self._log(f"re-verifying {run.label} in cell {now.label}…")
        self._start_send()
        self._work(self._reverify_and_send, run, scenario, now, group="board-send")

    def _reverify_and_send(self, run: Run, scenario, cell) -> None:  # a thread worker
        from dataclasses import replace

        try:
            pose = self.session.known_pose()
            if pose is None:
                raise BoardSessionError("not sent: the board is not armed (Arm first)")
            motion, why = self.app.planning.motion_from(
                scenario, run.result.trajectory, np.radians(pose)
            )
        except (PlannerRaised, PlanningError, BoardSessionError) as e:
            text = str(e) if str(e).startswith("not sent") else f"not sent: {e}"
            self.post_message(BoardEvent(text, error=True, send_failed=True))
            return
        if motion is None:
            self.post_message(
                BoardEvent(
                    f"not sent: {run.label} re-verified in cell {cell.label}: {why}",
                    error=True,
                    send_failed=True,
                )
            )
            return
        fresh = replace(run, scenario=scenario, motion=motion, why_no_motion="", cell=cell)
        self.post_message(
            BoardEvent(f"{run.label} re-verified in cell {cell.label}: it passes; sending")
        )
        self._send(fresh, motion)

    def _send(self, run: Run, motion=None) -> None:  # a thread worker
        worker = get_current_worker()
        try:
            motion = motion or self._motion_from_the_board(run)
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True, send_failed=True))
            return
        t, q = samples_deg(motion)
        rec = self.session.recording
        if rec is not None:
            try:
                rec.sent(run.scenario, run.result, run.label, t, q)
            except recording.RecordingUnavailable as e:
                self.post_message(Recorded(error=f"recording failed: {e}", board_lost=True))
                rec = None
        last = []

        def progress(p) -> None:
            last[:] = [p]
            self.post_message(SendProgressed(p))
            if rec is not None:  # the samples of the segments sent so far, as they go
                try:
                    rec.commanded(p.sent)
                except recording.RecordingUnavailable as e:
                    self.post_message(Recorded(error=f"recording failed: {e}", board_lost=True))

        try:
            rep = self.session.send(
                t,
                q,
                GRIPPER_DEG,
                cancel=worker.cancelled_event,  # f9 cancels the send as well as sending STOP
                progress=progress,
            )
        except BoardSessionError as e:
            self.post_message(BoardEvent(str(e), error=True, send_failed=True))
            return
        if rep.cancelled:
            done = last[0] if last else None
            sent = f"{done.sent} of {done.total}" if done else f"? of {rep.segments}"
            self.post_message(
                BoardEvent(f"send stopped by STOP: {sent} segments had been sent", stopped=True)
            )
            return
        self.post_message(
            BoardEvent(
                f"sent {rep.segments} segments in {rep.wall_s:.2f} s (resends {rep.resends}, "
                f"NAKs {rep.naks}, link quality {rep.link_quality:.0%}); the board runs its queue"
            )
        )

    def _motion_from_the_board(self, run: Run):
        """The motion to stream: the run's own when the board stands at its start; else the
        run's trajectory with the approach planned and verified from where the board stands
        (in the planning process, by core.pipeline.motion_for), so ARM never ramps and nothing
        unchecked moves. Raises BoardSessionError with the reason when none passes."""
        from hil.board import ramps_to

        pose = self.session.known_pose()
        if pose is None:
            raise BoardSessionError("not sent: the board is not armed (Arm first)")
        if not ramps_to(pose, samples_deg(run.motion)[1][0]):
            return run.motion
        where = ", ".join(f"{v:.1f}" for v in pose)
        try:
            motion, why = self.app.planning.motion_from(
                run.scenario, run.result.trajectory, np.radians(pose)
            )
        except (PlannerRaised, PlanningError) as e:
            raise BoardSessionError(f"not sent: {e}") from None
        if motion is None:
            raise BoardSessionError(f"not sent: from where the board stands ({where}°), {why}")
        self.post_message(
            BoardEvent(f"the board stands at ({where})°: approach planned and verified from there")
        )
        return motion

    @on(SendProgressed)
    @while_shown
    def _send_progressed(self, m: SendProgressed) -> None:
        self.panel.show_send(m.progress)

    def action_stop(self) -> None:
        """STOP, written here at once: three bytes past anything queued, no wait (hil.link's
        send_stop), so it never waits behind a worker. The panel shows STOPPED now."""
        if not self.session.connected:
            self.notify("STOP: no board connected", severity="warning")
            return
        self.stopped = True
        try:
            self.session.stop()
        except BoardSessionError as e:
            self._log(str(e), error=True)
            return
        finally:
            self.app.workers.cancel_group(self.app, "board-send")
        self.panel.show_stopped()
        self._log("STOP sent: the board holds until it is armed again", warning=True)

    def emergency_stop(self, why: str) -> None:
        """A board worker raised (a bug): STOP now, close the recording complete, disconnect;
        the session's state can no longer be trusted."""
        self.app.workers.cancel_group(self.app, "board-send")
        self.app.workers.cancel_group(self.app, "telemetry")
        was = self.session.connected
        self.session.shutdown(why)
        self._app_thread_priority(False)
        if was:
            self._log(f"{why}: STOP sent, the board disconnected", error=True)
        self.panel.set_connected(False)
        self.panel.show_hello("not connected")
        self.panel.clear_telemetry()
        self.telemetry = None
        self.send_start = None
        self._show_binding()

    @on(Button.Pressed, "#stop")
    def _stop_button(self) -> None:
        self.action_stop()

    @on(Button.Pressed, "#refresh-ports")
    def action_refresh_ports(self) -> None:
        self.panel.refresh_targets()

    # -- the board session's recording ----------------------------------------------------------

    def record_to(self, folder: str | None) -> None:
        """Record each board session into `folder` from now on (None: stop recording)."""
        self.record_folder = folder
        if folder is None:
            self._close_recording()
        elif self.session.connected:
            self._open_recording()

    def _open_recording(self) -> None:
        if self.record_folder is None or self.recording is not None:
            return
        try:
            self.recording = recording.BoardRecording(
                self.record_folder,
                self.session.target or "board",
                scenario=self.app.cell.name if self.app.cell is not None else "",
                hello=self.session.board.hello if self.session.board is not None else None,
            )
        except recording.RecordingUnavailable as e:
            self.post_message(Recorded(error=f"recording failed: {e}"))
            return
        self.post_message(Recorded(note=f"recording the board session to {self.recording.path}"))

    def _close_recording(self) -> None:
        rec, self.recording = self.recording, None
        if rec is None:
            return
        try:
            path = rec.close()
        except recording.RecordingUnavailable as e:
            self.post_message(Recorded(error=f"recording failed: {e}"))
            return
        self.post_message(Recorded(path=str(path)))

    def _recording_lost(self, error: str) -> None:
        """The session's recording failed: drop it and say so (once, with the first error)."""
        rec, self.recording = self.recording, None
        if rec is not None:
            try:
                rec.close()
            except recording.RecordingUnavailable:
                pass  # it failed already; the first failure is the one shown
        self.post_message(Recorded(error=error))

    @on(Recorded)
    def _recorded(self, m: Recorded) -> None:
        if m.board_lost:  # from a worker: the state changes here, on the main thread
            m.stop()
            self._recording_lost(m.error or "recording failed")
