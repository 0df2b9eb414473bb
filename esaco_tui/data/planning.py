"""The planners run in their own process, so drawing the screen never slows a plan.

Why a process and not a thread: measured (scripts/app_timing.py, docs/tui.md), a planner on a
thread of the app took 3-4x the CLI's `runtime_s` for the same seed. The colony's kernels
release the GIL, but between them (every iteration, on each of its threads) the planner must take
it back, and the app's main thread holds it for tens of milliseconds whenever it lays out and
renders the screen (a frame of this screen costs 20-60 ms of Python). Every hand-back waits up to
the interpreter's switch interval, hundreds of times per run. A child process has its own GIL.

`PlanningProcess` is plain code for the app's thread worker (no Textual): `plan(...)` blocks
until the run is done and returns an `esaco_tui.data.runs.Run`, calling `on_progress` with the
iterations done so far; `cancelled()` is polled and, when it turns true, the child's planner
raises `Cancelled` at its next iteration. The child is started when the `PlanningProcess` is made
(before the app runs) and loads the compiled kernels and the arm stage's libraries at once, while
the app opens; `start()` then warms it up on the scene the app opened (grid, arm mask, and a short
ESACO plan for the first uses), so the first plan a person asks for pays for none of that. A
child that dies is reported as `PlanningError` and replaced at the next call. Messages cross as
tuples on two queues; results are pickled (plain dataclasses and numpy arrays). The child is a
daemon process of the app's: it ends when `close()` is called or the app exits.
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
import os
import pickle
import queue
import sys
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from multiprocessing import resource_tracker

PROGRESS_PERIOD_S = 0.05  # at most one progress report per this long (and the first and last)


class PlanningError(RuntimeError):
    """The planning process failed (not the planner: that is a result); one-line message."""


class Cancelled(Exception):
    """The run was cancelled before it finished."""


class PlannerRaised(Exception):
    """The planner raised inside the planning process; the message names it, for the user."""


def _serve(jobs, out, cancel, plugins: Sequence[str]) -> None:
    """The child's loop: one job at a time from `jobs`, answers on `out`."""
    import gc

    # While it loads the kernels and the arm stage's libraries, the cyclic collector waits (as
    # in `esaco`, esaco_tui/cli.py); after, what exists is frozen and collection goes on.
    gc.disable()
    # the child shares the app's terminal: anything it printed would land on the screen
    quiet = os.open(os.devnull, os.O_WRONLY)
    os.dup2(quiet, 1)
    os.dup2(quiet, 2)
    # The ants walk on one thread here (unless ESACO_THREADS says otherwise): the app draws its
    # screen on the other core, and a second thread waits for it at every iteration's end
    # (ESACO's median `runtime_s` in the app, load 3.5 on 2 cores: 0.074 s on two threads,
    # 0.035 s on one, against 0.031 s for a plain `esaco plan` on two; docs/benchmarks.md).
    os.environ.setdefault("ESACO_THREADS", "1")
    for name in plugins:  # planners registered by import (as the app's own process did)
        importlib.import_module(name)
    from core import planners
    from esaco_tui.data.runs import plan_run

    # What every plan needs, loaded before the first job arrives: the app is still opening (a
    # second or two), and the first key pressed then waits for less (PlanningProcess.__init__).
    planners.warm_up()  # numba's kernels from disk
    from core.arm import pipeline as arm_pipeline

    arm_pipeline.preload()  # the arm stage's libraries
    gc.freeze()
    gc.enable()

    while True:
        job = jobs.get()
        if job is None:
            # Anything still queued reaches the app, then the child ends without the
            # interpreter's teardown (about 0.9 s with numba and pinocchio loaded), which the
            # app's quit would otherwise wait for (PlanningProcess._close_process).
            out.close()
            out.join_thread()
            os._exit(0)
        kind, ident, args = job
        if kind == "warm":
            # the cancel flag, set while warming, means a plan is waiting (PlanningProcess._call)
            out.put(("warm", ident, _warm(*args, hurry=cancel.is_set)))
            continue
        if kind == "motion":  # a run's trajectory verified from another pose (the board's)
            from core import pipeline

            scenario, trajectory, current = args
            try:
                motion, why, _s = pipeline.motion_for(scenario, trajectory, current=current)
                out.put(("done", ident, pickle.dumps((motion, why))))
            except Exception as e:  # noqa: BLE001 - reported to the app, never fatal
                text = f"the motion stage raised {type(e).__name__}: {e}"
                out.put(("raised", ident, (text, traceback.format_exc())))
            continue
        scenario, algorithm, seed = args
        progress = _Progress(out, ident)

        def planned(run, ident=ident) -> None:
            out.put(("planned", ident, pickle.dumps(run)))

        try:
            run = plan_run(
                scenario, algorithm, seed, progress=progress, cancel=cancel.is_set, planned=planned
            )
        except planners.Cancelled:
            out.put(("cancelled", ident, None))
        except Exception as e:  # noqa: BLE001 - any planner's failure is reported, never fatal
            text = f"{algorithm} seed {seed} raised {type(e).__name__}: {e}"
            out.put(("raised", ident, (text, traceback.format_exc())))
        else:
            try:  # pickled here: a result that cannot cross is an error, not a lost answer
                out.put(("done", ident, pickle.dumps(run)))
            except Exception as e:  # noqa: BLE001 - pickling errors come in many types
                out.put(("raised", ident, (f"{algorithm} seed {seed}: result not sent: {e}", "")))


class _Progress:
    """The planner's progress callback in the child: at most one report per
    PROGRESS_PERIOD_S (and the first and the last), carrying the best lengths since the last,
    so a fast colony cannot flood the queue or the interface."""

    def __init__(self, out, ident: int) -> None:
        self.out, self.ident = out, ident
        self.last = 0.0
        self.pending: list[float] = []

    def __call__(self, it: int, of: int, best: float) -> None:
        self.pending.append(best)
        now = time.monotonic()
        if it == 1 or it == of or now - self.last >= PROGRESS_PERIOD_S:
            self.last = now
            self.out.put(("progress", self.ident, (it, of, self.pending)))
            self.pending = []


def _warm(scenario, hurry: Callable[[], bool] = lambda: False) -> str:
    """Load what a first plan needs; returns what was done, for the app's status line.

    The kernels and the scene's grid and arm mask come first: a plan needs them in any case.
    The short run that follows only pays first uses (the arm stage's libraries) ahead, so it is
    skipped when `hurry()` says a plan is already waiting: that plan then pays them itself,
    about 0.1 s, instead of waiting for the whole warm-up run."""
    t0 = time.perf_counter()
    from core import planners
    from esaco_tui.data.runs import plan_run

    planners.warm_up()  # the compiled kernels
    if scenario is None:
        return f"planner ready ({time.perf_counter() - t0:.1f} s)"
    from dataclasses import replace

    try:
        planners.make_problem(scenario)  # the grid and the arm mask, kept for the plan
    except Exception:  # noqa: BLE001 - the plan itself reports a scene's problem
        pass
    if hurry():
        return f"planner ready ({time.perf_counter() - t0:.1f} s; a plan was waiting)"
    try:
        # the colony, its final path and the arm stage, in one short run (an A* run before it
        # cost a second arm stage, which a key pressed at once waited for)
        short = replace(scenario.planner, iterations=min(3, scenario.planner.iterations))
        plan_run(replace(scenario, planner=short), "esaco", scenario.planner.seed)
    except Exception as e:  # noqa: BLE001 - a scene A* cannot plan still gets planned later
        return f"planner ready; warming up on this scene failed: {type(e).__name__}: {e}"
    return f"planner ready ({time.perf_counter() - t0:.1f} s to warm up)"


@contextmanager
def _main_script_hidden():
    """While a spawned child starts: multiprocessing's spawn runs the parent's main script again
    in the child, as `__mp_main__`, in case what it pickled lives there. The app's is
    `esaco-tui`, whose top line imports the whole app (Textual, its widgets, plotext: about
    0.45 s of the child's start, on the core the app itself is opening on), and the child's
    target lives in this module, so the script (or the module run with `-m`) is left out, as
    multiprocessing does for a main module without a file (an interactive session). Planners
    the app registers by import come by name (`plugins`)."""
    main = sys.modules.get("__main__")
    if main is None or not hasattr(main, "__file__"):
        yield
        return
    path, spec = main.__file__, getattr(main, "__spec__", None)
    del main.__file__
    main.__spec__ = None  # `python -m esaco_tui.app`: spawn would import it by name
    try:
        yield
    finally:
        main.__file__, main.__spec__ = path, spec


class PlanningProcess:
    """One child process that plans, one job at a time (see the module docstring)."""

    def __init__(self, plugins: Sequence[str] = ()) -> None:
        """Make it before the app runs: multiprocessing's resource tracker (a helper process
        that cleans up the queues' semaphores) is started here, as it needs the real stderr,
        which a running Textual app has replaced."""
        self._ctx = mp.get_context("spawn")  # the app has threads: never fork it
        resource_tracker.ensure_running()
        self._plugins = tuple(plugins)
        self._lock = threading.Lock()  # one job at a time, across the app's threads
        self._proc = None
        self._jobs = self._out = self._cancel = None
        self._ident = 0
        self._busy = None  # the kind of the job running, while one runs
        # Started now, before the app runs: the child loads the kernels and the arm stage's
        # libraries while the app itself imports, composes and lays out its screen.
        with self._lock:
            self._ensure()

    def _ensure(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        self._close_process()
        self._jobs, self._out = self._ctx.Queue(), self._ctx.Queue()
        self._cancel = self._ctx.Event()
        self._proc = self._ctx.Process(
            target=_serve,
            args=(self._jobs, self._out, self._cancel, self._plugins),
            name="esaco-planner",
            daemon=True,
        )
        with _main_script_hidden():
            self._proc.start()

    def _call(self, kind: str, args, on_message, cancelled: Callable[[], bool]):
        """Send one job and wait for its answer, relaying progress and cancel meanwhile."""
        while not self._lock.acquire(timeout=0.1):
            if cancelled():
                raise Cancelled()
            if self._busy == "warm" and self._cancel is not None and not self._cancel.is_set():
                self._cancel.set()  # a plan waits: the warm-up skips what it need not do
        self._busy = kind
        try:
            self._ensure()
            proc, jobs, out, cancel = self._proc, self._jobs, self._out, self._cancel
            self._ident += 1
            ident = self._ident
            cancel.clear()
            jobs.put((kind, ident, args))
            while True:
                if cancelled() and not cancel.is_set():
                    cancel.set()
                try:
                    what, who, payload = out.get(timeout=0.05)
                except (queue.Empty, OSError, ValueError):  # nothing yet, or closed by close()
                    if not proc.is_alive():
                        code = proc.exitcode
                        # the traceback keeps this frame: let the queues go (their semaphores
                        # would otherwise be reported as leaked at exit)
                        jobs = out = cancel = None  # noqa: F841
                        raise PlanningError(
                            f"the planning process stopped (exit code {code}); it is restarted "
                            "for the next run"
                        ) from None
                    continue
                if who != ident:
                    continue  # the tail of a job given up on before
                if what in ("progress", "planned"):
                    on_message(what, payload)
                    continue
                return what, payload
        finally:
            self._busy = None
            self._lock.release()

    def start(self, scenario=None, cancelled: Callable[[], bool] = lambda: False) -> str:
        """Start the child if needed and warm it up on `scenario`; returns a status line."""
        what, payload = self._call("warm", (scenario,), lambda what, p: None, cancelled)
        return payload

    def plan(
        self,
        scenario,
        algorithm: str,
        seed: int,
        on_progress: Callable[[int, int, list[float]], None] | None = None,
        cancelled: Callable[[], bool] = lambda: False,
        on_planned: Callable[[object], None] | None = None,
    ):
        """Plan one run in the child; returns its `Run`. `on_planned` gets the run as soon as it
        is planned and timed, before its motion is verified (not called when there is no motion
        to verify). Raises `Cancelled`, `PlannerRaised` (the planner failed: its message) or
        `PlanningError` (the process failed)."""

        def relay(what: str, payload) -> None:
            if what == "progress" and on_progress is not None:
                on_progress(*payload)
            elif what == "planned" and on_planned is not None:
                on_planned(pickle.loads(payload))

        what, payload = self._call("plan", (scenario, algorithm, seed), relay, cancelled)
        if what == "cancelled":
            raise Cancelled()
        if what == "raised":
            raise PlannerRaised(payload[0])
        return pickle.loads(payload)

    def motion_from(self, scenario, trajectory, current_rad, cancelled=lambda: False):
        """(Motion or None, why not): `trajectory` (a run's planned ArmTrajectory) with its
        approach planned and verified from `current_rad` (where the board stands), by the same
        pipeline stage as every motion (core.pipeline.motion_for). Raises `PlannerRaised` or
        `PlanningError` like `plan`."""
        args = (scenario, trajectory, tuple(float(v) for v in current_rad))
        what, payload = self._call("motion", args, lambda what, p: None, cancelled)
        if what == "raised":
            raise PlannerRaised(payload[0])
        return pickle.loads(payload)

    def _close_process(self) -> None:
        proc, self._proc = self._proc, None
        if proc is None:
            return
        if proc.is_alive():
            try:
                self._jobs.put(None)
            except (OSError, ValueError):  # the queue is already closed
                pass
            proc.join(timeout=1.0)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=1.0)
        for q in (self._jobs, self._out):
            if q is not None:
                q.cancel_join_thread()
                q.close()
        # dropped, so their semaphores are released now and not reported as leaked at exit
        self._jobs = self._out = self._cancel = None

    def close(self) -> None:
        """Stop the child (a running job is abandoned)."""
        if self._cancel is not None:
            self._cancel.set()
        # a running job sees the cancel and ends within an iteration; one that does not is
        # abandoned (its thread then finds the child gone)
        locked = self._lock.acquire(timeout=1.0)
        try:
            self._close_process()
        finally:
            if locked:
                self._lock.release()
