"""The board tab's controls and read-outs: target, connect, arm, send, STOP, the board's HELLO,
the trajectory chosen, live telemetry and the log. Display only: what the buttons do is in
esaco_tui/tabs/board.py.

STOP and Send come first, in the top row, so they stay on screen in the narrowest terminal
(80x24). The counters of a send are of that send only (from the board's own counts at its start);
the board's totals since its boot are labelled as such; link health is from the host's counts,
which cannot exceed each other (frames written, of which resends)."""

from __future__ import annotations

from rich.console import Group
from rich.table import Table
from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Horizontal, Vertical
from textual.widgets import Button, Label, Log, ProgressBar, Select, Static

from esaco_tui.data.board_session import SIM, Telemetry, list_targets

JOINTS = ("q1", "q2", "q3", "q4", "q5", "q6", "gripper")


def joint_bar(value: float, lo: float, hi: float, width: int = 24) -> Text:
    frac = 0.0 if hi <= lo else min(1.0, max(0.0, (value - lo) / (hi - lo)))
    pos = round(frac * (width - 1))
    zero = round(min(1.0, max(0.0, (0 - lo) / (hi - lo))) * (width - 1)) if hi > lo else 0
    t = Text()
    for i in range(width):
        if i == pos:
            t.append("█", "bold #ffd75f")
        elif i == zero:
            t.append("┊", "#808080")
        else:
            t.append("─", "#4e4e4e")
    return t


class BoardPanel(Vertical):
    """The board tab's widgets; `set_*` and `show_*` update them."""

    def compose(self) -> ComposeResult:
        with Horizontal(classes="board-row"):
            yield Button("STOP (f9)", id="stop", variant="error", compact=True)
            yield Button("Send", id="send", compact=True, disabled=True)
            yield Button("Arm", id="arm", compact=True, disabled=True)
        with Horizontal(classes="board-row"):
            yield Button("Connect", id="connect", variant="primary", compact=True)
            yield Button("Disconnect", id="disconnect", compact=True, disabled=True)
        with Horizontal(classes="board-row"):
            yield Label("target", classes="board-label")
            yield Select(
                [(label, t) for label, t in list_targets()],
                value=SIM,
                allow_blank=False,
                compact=True,
                id="target",
            )
            yield Button("Refresh", id="refresh-ports", compact=True)
        yield Static("not connected", id="hello")
        yield Static("", id="cell")
        yield Static("trajectory: select a result in the runs tab", id="trajectory")
        yield Static("", id="send-progress")
        yield Static("", id="state")
        yield Static("", id="telemetry")
        with Horizontal(classes="board-row"):
            yield Label("queue", classes="board-label")
            yield ProgressBar(total=16, show_eta=False, show_percentage=False, id="queue")
            yield Label("", id="queue-text")
        yield Static("", id="health")
        yield Log(id="board-log", max_lines=200)

    def on_mount(self) -> None:
        self.set_connected(False)

    def refresh_targets(self) -> None:
        sel = self.query_one("#target", Select)
        current = sel.value
        targets = list_targets()
        sel.set_options([(label, t) for label, t in targets])
        sel.value = current if current in [t for _, t in targets] else SIM

    @property
    def target(self) -> str:
        v = self.query_one("#target", Select).value
        return v if isinstance(v, str) else SIM

    def set_connected(self, connected: bool, busy: bool = False) -> None:
        self.query_one("#connect", Button).disabled = connected or busy
        self.query_one("#disconnect", Button).disabled = not connected
        self.query_one("#arm", Button).disabled = not connected
        self.query_one("#send", Button).disabled = not connected
        self.query_one("#target", Select).disabled = connected or busy

    def log(self, line: str) -> None:
        self.query_one("#board-log", Log).write_line(line)

    def show_hello(self, text: str) -> None:
        self.query_one("#hello", Static).update(text)

    def show_trajectory(self, text: str) -> None:
        self.query_one("#trajectory", Static).update(text)

    def show_cell(self, text: str, mismatch: bool) -> None:
        cell = self.query_one("#cell", Static)
        cell.update(text)
        cell.set_class(mismatch, "mismatch")

    _progress = None  # the current send's last hil.board.StreamProgress
    _board_send: tuple[int, int] | None = None  # this send's (queued, executed) at the board

    def start_send(self) -> None:
        """A new send: the last one's figures go."""
        self._progress = None
        self._board_send = None
        line = self.query_one("#send-progress", Static)
        line.display = True
        line.update("this send: starting")

    def show_send(self, p) -> None:
        """A send's progress (hil.board.StreamProgress: this send's segments only)."""
        self._progress = p
        self._show_send_line()

    def _show_send_line(self) -> None:
        """The host's figures of this send (sent, acknowledged) beside the board's own (queued,
        executed: its STATUS counters less their values when the send started)."""
        p = self._progress
        if p is None and self._board_send is None:
            return
        text = "this send:"
        if p is not None:
            text += f" {p.sent}/{p.total} segments sent, {p.acknowledged} acknowledged;"
        if self._board_send is not None:
            queued, executed = self._board_send
            text += f" board: {queued} queued, {executed} executed"
        elif p is not None:
            text += f" {p.executed} executed"
        if p is not None:
            text += f"; resends {p.resends}, NAKs {p.naks}"
        line = self.query_one("#send-progress", Static)
        if not line.display:
            line.display = True
        line.update(text, layout=False)  # a fixed-size box (app.tcss): no layout of the screen

    def show_stopped(self) -> None:
        """STOP was just written: say so before the next STATUS confirms it."""
        self.query_one("#state", Static).update(
            Text.assemble(("state ", "bold"), ("STOPPED", "bold red"), " (STOP sent)")
        )

    def clear_telemetry(self) -> None:
        """Disconnected: nothing read from the board stays on screen."""
        for name in ("#state", "#telemetry", "#health"):
            self.query_one(name, Static).update("")
        self.query_one("#queue-text", Label).update("")
        self._progress = self._board_send = None
        self.query_one("#queue", ProgressBar).update(total=16, progress=0)
        line = self.query_one("#send-progress", Static)
        line.update("")
        line.display = False

    def show_telemetry(self, tm: Telemetry, limits, send_start=None) -> None:
        table = Table.grid(padding=(0, 1))
        table.add_column(justify="left", style="bold")
        table.add_column(justify="right")
        table.add_column()
        for name, v, lim in zip(JOINTS, tm.q_deg, limits):
            table.add_row(name, f"{v:+7.1f}°", joint_bar(v, lim.min_deg, lim.max_deg))
        state_style = {"STOPPED": "bold red", "MOVING": "bold green"}.get(tm.state, "bold")
        # each STATUS (10 a second) repaints fixed-size boxes (app.tcss) without a layout of the
        # whole screen, which costs tens of milliseconds on the app's thread (docs/tui.md)
        self.query_one("#state", Static).update(
            Text.assemble(
                ("state ", "bold"),
                (tm.state, state_style),
                f"  last error {tm.last_error}  uptime {tm.uptime_ms / 1000:.1f} s",
            ),
            layout=False,
        )
        self.query_one("#telemetry", Static).update(Group(table), layout=False)
        q = self.query_one("#queue", ProgressBar)
        q.update(total=max(1, tm.queue_depth), progress=tm.queue_fill)
        text = f"{tm.queue_fill}/{tm.queue_depth}"
        if send_start is not None:  # this send's segments, from the board's counts at its start
            ex0, qu0 = send_start
            self._board_send = (
                (tm.segments_queued - qu0) % 65536,
                (tm.segments_executed - ex0) % 65536,
            )
            self._show_send_line()
        text += f"  board since boot: executed {tm.segments_executed} of {tm.segments_queued}"
        self.query_one("#queue-text", Label).update(text, layout=False)
        # the host's counts: every resend is one of the frames written, so resends <= written
        written = tm.frames_sent + tm.resends
        quality = tm.frames_sent / written if written else 1.0
        healthy = tm.timeouts == 0 and quality >= 0.95
        self.query_one("#health", Static).update(
            Text.assemble(
                ("link ", "bold"),
                ("ok" if healthy else "degraded", "green" if healthy else "yellow"),
                f" {quality:.0%}: {written} frames written, {tm.resends} of them resends;"
                f" timeouts {tm.timeouts}; board since boot: NAKs {tm.naks}, bad CRC {tm.bad_crc}",
            ),
            layout=False,
        )
