"""The convergence plot of the runs tab: best length so far (cm) per iteration (plotext)."""

from __future__ import annotations

import math
import time

from textual_plotext import PlotextPlot


class ConvergencePlot(PlotextPlot):
    """Best length so far (cm) against the iteration, for the finished runs and the live one."""

    def on_mount(self) -> None:
        self.series: list[tuple[str, list[float]]] = []
        self.live: tuple[str, list[float]] | None = None
        self._drawn = 0.0
        self.redraw()

    def clear_series(self) -> None:
        self.series = []
        self.live = None
        self.redraw()

    def redraw_soon(self) -> None:
        """Redraw at most four times a second while a run streams its progress."""
        if time.monotonic() - self._drawn > 0.25:
            self.redraw()

    def redraw(self) -> None:
        self._drawn = time.monotonic()
        plt = self.plt
        plt.clear_data()
        live = self.live[0] if self.live else (self.series[-1][0] if self.series else "")
        plt.title(f"best length/cm  {live}".rstrip())
        plt.xlabel("iteration")
        # the live run and the last three finished ones, unlabelled: a legend would fill the plot
        shown = self.series[-3:] + ([self.live] if self.live else [])
        for _, ys in shown:
            pts = [(i + 1, y) for i, y in enumerate(ys) if y is not None and math.isfinite(y)]
            if pts:
                plt.plot([p[0] for p in pts], [p[1] for p in pts], marker="braille")
        self.refresh()
