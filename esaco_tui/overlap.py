"""`esaco plan` in a cold process: the planner in a child while this process loads the arm stage.

Most of a cold `esaco plan` is imports, and the two halves of a run need different ones: the
planning half (`core.pipeline.plan_half`) numba and its compiled kernels; the arm half
(`arm_half`: IK, timing, the whole-arm check, energy, grasp, the motion) scipy.spatial,
scipy.interpolate, toppra, pinocchio, python-fcl and pymunk. Neither needs the other's, so on two
cores they load at the same time:

- the process forks before either is imported; the child plans every run in turn and sends each
  run's planning half through a pipe, pickled without the grid (`Planned.portable`). It plans on
  the kernels compiled ahead of time when `./dev.sh setup` has built them (core.jit, core.aot:
  milliseconds to import, where numba and its first kernel take 0.5-0.6 s), else on numba's JIT;
- this process imports the arm stage's libraries (`core.arm.pipeline.preload`), builds the same
  problem (the grid and the arm's allowed cells are a function of the scenario,
  `core.planners.make_problem`, and come from the same caches), keeps the board motion's
  approach (home to the start's IK, the same for every run) that a child on the built kernels,
  far ahead, found after its first plan and sent (`core.arm.motion.keep_leg`), or else finds it
  itself (`prepare_approach`), and runs each run's arm half as it arrives, while the child plans
  the next.

The output is the one process's, key for key, but for the timing keys
(tests/unit/test_overlap.py). A run the child cannot plan gives the same error it would in one
process; Ctrl-C stops both; a child that dies is a one-line error. Used only where there is
something to gain: the platform forks, the run has an arm stage, numba and toppra are not loaded
yet (a served run, the app's planning process and the tests' own process have them), no other
thread runs, and ESACO_OVERLAP is not "off" (docs/benchmarks.md has the A/B figures).
"""

from __future__ import annotations

import collections
import os
import sys
import threading
from contextlib import contextmanager

ENV = "ESACO_OVERLAP"
_kept_here = 0  # > 0 inside `in_this_process()`


@contextmanager
def in_this_process():
    """Plan in this process whatever `worth_it` would say: for a warm-up, whose point is to
    load the planner's libraries here (`esaco serve`'s)."""
    global _kept_here
    _kept_here += 1
    try:
        yield
    finally:
        _kept_here -= 1


def worth_it(scenario) -> bool:
    """Whether `start` would split this process's runs of `scenario` (see the module's text)."""
    if _kept_here or os.environ.get(ENV, "auto").strip().lower() in ("off", "0", "no", "false"):
        return False
    if not hasattr(os, "fork") or threading.active_count() != 1:
        return False
    if "numba" in sys.modules or "toppra" in sys.modules:
        return False  # warm already: nothing to load beside the planner
    from core.arm.preset import NONE

    return scenario.arm is None or scenario.arm.urdf is not None or scenario.arm.preset != NONE


class ChildFailed(Exception):
    """The planning child ended without sending a run (killed, out of memory), or sent one this
    process cannot complete."""


class PlanningChild:
    """The child process planning `seeds` in turn; `next()` gives each run's Planned, completed
    with this process's problem and arm model, in order."""

    def __init__(self, scenario, pid: int, conn) -> None:
        self.scenario = scenario
        self.pid = pid
        self._conn = conn
        self._problem = None
        self._arm = None
        self._ready = False
        self._waiting = collections.deque()  # messages read ahead (`_read_ahead`)

    def _prepare(self) -> None:
        """This process's share of the first run: the arm stage's libraries, its arm and problem."""
        from core import planners
        from core.arm import pipeline as arm_pipeline
        from core.arm.preset import ArmPreset
        from core.grid import NoPathError

        arm_pipeline.preload()
        self._arm = arm_pipeline.arm_of(self.scenario)
        try:
            self._problem = planners.make_problem(self.scenario, arm=True)
        except NoPathError:
            self._problem = None  # the child says so, in the run's own words
        if self._problem is not None and isinstance(self._arm, ArmPreset):
            from core.arm import motion

            # The board motion's approach (home to the start's IK): a child ahead of this process
            # has sent it after its first plan (`_plan_in_child`); else find it here while the
            # child still plans.
            if not self._read_ahead():
                motion.prepare_approach(self.scenario, self._arm)
        self._ready = True

    def _read_ahead(self) -> bool:
        """Read what the child has sent so far without waiting, keeping the legs it found
        (`core.arm.motion.keep_leg`) and the rest for `next`; whether a leg was kept."""
        kept = False
        while True:
            try:
                if not self._conn.poll(0):
                    return kept
                message = self._conn.recv()
            except (EOFError, OSError):
                return kept  # `next` says so when it needs a message
            if message[0] == "leg":
                self._keep(message[1])
                kept = True
            else:
                self._waiting.append(message)

    def _keep(self, entry) -> None:
        from core.arm import motion

        motion.keep_leg(entry)

    def _recv(self):
        if self._waiting:
            return self._waiting.popleft()
        while True:
            message = self._conn.recv()
            if message[0] != "leg":
                return message
            self._keep(message[1])

    def next(self):
        """The next run's `core.pipeline.Planned`; raises what the child's run raised (a Ctrl-C
        there as KeyboardInterrupt), or ChildFailed."""
        if not self._ready:
            self._prepare()
        try:
            kind, value = self._recv()
        except (EOFError, OSError):
            status = self._reap()
            raise ChildFailed(
                f"the planning process ended without a result ({_status_text(status)})"
            ) from None
        if kind == "cancelled":
            raise KeyboardInterrupt
        if kind == "error":
            raise value
        if value.ended is not None:
            return value
        if self._problem is None:  # the child built the grid this process could not
            raise ChildFailed(
                "the planning process found a path on a grid this one could not build"
            )
        return value.with_arm(self._problem, self._arm)

    def _reap(self):
        if self.pid is None:
            return None
        try:
            _, status = os.waitpid(self.pid, 0)
        except ChildProcessError:
            status = None
        self.pid = None
        return status

    def close(self) -> None:
        """End the child (if it still runs) and reap it."""
        try:
            self._conn.close()
        except OSError:
            pass
        if self.pid is not None:
            try:
                os.kill(self.pid, 9)
            except ProcessLookupError:
                pass
            self._reap()


def _status_text(status) -> str:
    if status is None:
        return "unknown status"
    if os.WIFSIGNALED(status):
        return f"killed by signal {os.WTERMSIG(status)}"
    return f"exit status {os.WEXITSTATUS(status)}"


def start(scenario, seeds: list[int]) -> PlanningChild | None:
    """Fork the planning child for `seeds` when `worth_it`; None otherwise (plan here)."""
    if not worth_it(scenario):
        return None
    from multiprocessing.connection import Pipe

    _both_halves_use()
    recv_end, send_end = Pipe(duplex=False)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        pid = os.fork()
    except OSError:  # no process to spare (EAGAIN, ENOMEM): plan in this one, as without it
        recv_end.close()
        send_end.close()
        return None
    if pid == 0:  # the child: plan, send, never return into the caller's code
        code = 0
        try:
            recv_end.close()
            _plan_in_child(scenario, seeds, send_end)
        except BaseException:  # noqa: BLE001 - whatever happens, the child ends here
            code = 1
        finally:
            os._exit(code)
    send_end.close()
    return PlanningChild(scenario, pid, recv_end)


def _both_halves_use() -> None:
    """Import, once and before the fork, what both processes would otherwise import each:
    scipy.linalg (numba checks its BLAS on the first kernel; scipy.spatial and scipy.interpolate
    build on it), python-fcl and the project's planning modules. The child's way to its plan is
    as long either way; the command's CPU is about 0.2 s less."""
    import fcl  # noqa: F401
    import scipy.linalg  # noqa: F401

    from core import pipeline, planners  # noqa: F401
    from core.arm import collision, mask  # noqa: F401
    from core.arm import pipeline as arm_pipeline  # noqa: F401


def _plan_in_child(scenario, seeds, conn) -> None:
    # Only this process writes the command's output: the child's stdout goes nowhere.
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.close(devnull)
    sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - for the child's short life
    from core import jit, kernels

    # the kernels compiled ahead of time, if built: no numba to load (core.jit)
    if not jit.use_aot() and jit.ENV not in os.environ and sys.stderr.isatty():
        from core import aot

        if aot.stale() and kernels.notify is not None:
            kernels.notify(
                "the kernels compiled ahead of time are for other sources (`./dev.sh setup` "
                "builds them again); this plan loads numba"
            )
    from core import pipeline
    from core.planners import Cancelled
    from esaco_tui.cli_common import interrupted

    try:
        for i, seed in enumerate(seeds):
            if interrupted():
                raise Cancelled
            planned = pipeline.plan_half(scenario, seed=seed, cancel=interrupted)
            conn.send(("planned", planned.portable()))
            if i == 0 and planned.ended is None and jit.mode() == "aot":
                _send_approach(scenario, planned.arm_model, conn)
    except (Cancelled, KeyboardInterrupt):
        _send(conn, ("cancelled", None))
    except (BrokenPipeError, ConnectionResetError):
        return  # the command has ended: nobody to tell
    except Exception as e:  # noqa: BLE001 - handed over, raised there as in one process
        if os.environ.get("ESACO_DEBUG"):
            import traceback

            traceback.print_exc()
        try:
            _send(conn, ("error", e), strict=True)
        except Exception:  # noqa: BLE001 - an exception that does not pickle: its words
            _send(conn, ("error", RuntimeError(f"{type(e).__name__}: {e}")))


def _send_approach(scenario, arm, conn) -> None:
    """The board motion's approach of the runs (home to the start's IK, the same for every run),
    for the command to keep: on the kernels compiled ahead of time this process has planned well
    before the command has loaded the arm stage, and finding it here takes it off the command's
    way (core.arm.motion.prepare_approach; it needs only kinematics and python-fcl)."""
    from core.arm import motion
    from core.arm.preset import ArmPreset

    if not isinstance(arm, ArmPreset):
        return
    try:
        entry = motion.prepare_approach(scenario, arm)
    except Exception:  # noqa: BLE001 - not the run's error: the command finds the leg itself
        if os.environ.get("ESACO_DEBUG"):
            import traceback

            traceback.print_exc()
        return
    if entry is not None:
        conn.send(("leg", entry))


def _send(conn, message, strict: bool = False) -> None:
    try:
        conn.send(message)
    except (BrokenPipeError, ConnectionResetError):
        pass
    except Exception:
        if strict:
            raise
