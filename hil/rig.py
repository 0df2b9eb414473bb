"""A board under test: the simulated Uno (`sim`) or a real one on a serial port, behind one API,
so the conformance suite and `esaco hil selftest` run the same checks on both."""

from __future__ import annotations

from hil.board import Board
from hil.sim import SimulatedUno


class Rig:
    def __init__(self, port: str = "sim") -> None:
        self.uno: SimulatedUno | None = None
        if port == "sim":
            self.uno = SimulatedUno.with_firmware()
            self.port = self.uno.port
        else:
            self.port = port
        self.name = "sim" if self.uno else port

    @property
    def is_sim(self) -> bool:
        return self.uno is not None

    def connect(self, port: str | None = None, **kw) -> Board:
        return Board.connect(port or self.port, **kw)

    def reset(self, board: Board) -> None:
        """Reset the board in mid-session: the emulated reset, or a DTR pulse on a real Uno."""
        if self.uno:
            self.uno.reset()
        else:
            board.link.pulse_dtr()

    def cycle(self) -> int | None:
        return self.uno.cycle() if self.uno else None

    def close(self) -> None:
        if self.uno:
            self.uno.close()

    def __enter__(self) -> Rig:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
