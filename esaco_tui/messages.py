"""What the app's thread workers report, and what one tab tells the app.

Workers never write an attribute of the app or a widget: they post one of these (post_message is
safe from any thread), and a handler on the main thread changes the state (as harlequin's
`messages.py`). A worker that raises is handled in one place, `EsacoApp._worker_failed`.
"""

from __future__ import annotations

from textual.message import Message

# -- the scenario -------------------------------------------------------------------------------


class DocumentChanged(Message):
    """The scenario tab's document was edited, opened, replaced or saved."""

    def __init__(self, document) -> None:
        super().__init__()
        self.document = document


# -- runs ---------------------------------------------------------------------------------------


class PlannerReady(Message):
    """The planning process is up and warm (or says why warming up failed)."""

    def __init__(self, text: str, ok: bool = True) -> None:
        super().__init__()
        self.text, self.ok = text, ok


class RunStarted(Message):
    def __init__(self, index: int) -> None:
        super().__init__()
        self.index = index


class RunProgressed(Message):
    """Iterations done so far, with the best lengths (metres) of those since the last report."""

    def __init__(self, index: int, iteration: int, of: int, bests_m: list[float]) -> None:
        super().__init__()
        self.index, self.iteration, self.of, self.bests_m = index, iteration, of, bests_m


class RunFinished(Message):
    """A run ended with a result (a success or not): `run` is an esaco_tui.data.runs.Run."""

    def __init__(self, index: int, run) -> None:
        super().__init__()
        self.index, self.run = index, run


class RunVerified(Message):
    """The motion stage answered for a run shown earlier: `run` replaces it (with its Motion,
    or the reason there is none)."""

    def __init__(self, index: int, run) -> None:
        super().__init__()
        self.index, self.run = index, run


class RunFailed(Message):
    """A run ended without a result: the planner raised ("error") or it was cancelled."""

    def __init__(self, index: int, text: str, state: str = "error") -> None:
        super().__init__()
        self.index, self.text, self.state = index, text, state


class RunsDone(Message):
    def __init__(self, finished: int, total: int, cancelled: bool) -> None:
        super().__init__()
        self.finished, self.total, self.cancelled = finished, total, cancelled


class RunChosen(Message):
    """The runs tab's selection changed: `run` is the chosen esaco_tui.data.runs.Run."""

    def __init__(self, run) -> None:
        super().__init__()
        self.run = run


# -- the board ----------------------------------------------------------------------------------


class BoardEvent(Message):
    """A board worker's report: a log line, and optionally a new state.

        `connected` (True/False) when the connection changed, `hello` the board's HELLO, `stopped`
        whether the board now holds after a STOP (False once it is armed again), `send_failed` when
        a send ended early (after a STOP that is what was asked for), `rebound` when the board was
    bound to the cell shown (armed in it)."""

    def __init__(
        self,
        text: str,
        *,
        error: bool = False,
        connected: bool | None = None,
        hello=None,
        stopped: bool | None = None,
        send_failed: bool = False,
        rebound: bool = False,
    ) -> None:
        super().__init__()
        self.text, self.error, self.connected = text, error, connected
        self.hello, self.stopped, self.send_failed = hello, stopped, send_failed
        self.rebound = rebound


class SendProgressed(Message):
    """How far a send has got: hil.board.StreamProgress."""

    def __init__(self, progress) -> None:
        super().__init__()
        self.progress = progress


class TelemetryRead(Message):
    def __init__(self, telemetry) -> None:
        super().__init__()
        self.telemetry = telemetry


# -- recording ----------------------------------------------------------------------------------


class Recorded(Message):
    """A recording file was written (path), could not be (error), or is being written (note).
    With `board_lost`, the board session's recording failed and must be closed."""

    def __init__(
        self,
        path: str | None = None,
        error: str | None = None,
        *,
        note: str | None = None,
        board_lost: bool = False,
    ) -> None:
        super().__init__()
        self.path, self.error, self.note, self.board_lost = path, error, note, board_lost
