"""`esaco hil ...`: talk to a board (the simulated Uno by default, or a serial port).

esaco hil selftest [--port sim|PORT]   the core conformance checks, a pass/fail summary
esaco hil hello    [--port sim|PORT]   open the port, print the board's HELLO and STATUS
esaco hil ports                        list the ports: `sim` and the serial ports found
esaco hil stream   [--port sim|PORT] [--duration S] [--dt S] [--seed N] [--amplitude DEG]
                   [--scene SCENARIO.toml]
                                       a synthetic test motion from home and back, verified
                                       like a plan's (the scene's arm and obstacles; on `sim`
                                       without --scene the arm alone, a real port needs one),
                                       then streamed; a refused one is not sent (exit 1)
esaco hil stream   --plan SCENARIO.toml|RUN.json|-
                                       plan (or take an `esaco plan --json` run), verify its
                                       motion (core.pipeline) and stream only that Motion; a failed
                                       or point-only plan is refused (exit 1), bad input exit 2
esaco hil sim      [--firmware ELF]    run a simulated Uno and print its pty until Ctrl-C

While `stream` runs it prints its progress (segments sent and executed, link quality) on
stderr; Ctrl-C, SIGTERM or SIGHUP (the terminal closed) sends the real-time STOP byte first,
then reports and exits (130, 143, 129). `selftest` turns the same signals into an exception in
the check that runs, which STOPs the board as it propagates (hil.board.Board). Only SIGKILL
is left to the firmware's host-silence hold.
"""

from __future__ import annotations

import argparse
import signal
import sys
import time


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "hil", help="talk to a board: the simulated Uno (--port sim) or a serial port"
    )
    hsub = p.add_subparsers(dest="hil_command", required=True, metavar="HIL_COMMAND")

    def port_arg(sp):
        sp.add_argument(
            "--port",
            default="sim",
            help="'sim' (the simulated Uno, default) or a serial port such as /dev/ttyACM0 "
            "(`esaco hil ports` lists them)",
        )

    sp = hsub.add_parser("selftest", help="run the core conformance checks and print a summary")
    port_arg(sp)
    sp = hsub.add_parser("hello", help="connect and print the board's HELLO and STATUS")
    port_arg(sp)
    hsub.add_parser("ports", help="list the ports to pass as --port: sim and the serial ports")
    sp = hsub.add_parser(
        "stream",
        help="arm at the trajectory's first pose and stream it: a synthetic one, or --plan's",
        description="Arm the board at the trajectory's first pose (it ramps there within the "
        "speed limits if it knows its pose) and stream the trajectory as segments, printing "
        "progress on stderr. Ctrl-C sends STOP first.",
    )
    port_arg(sp)
    sp.add_argument(
        "--duration", type=float, default=4.0, help="synthetic trajectory: seconds (default 4)"
    )
    sp.add_argument(
        "--dt", type=float, default=0.04, help="synthetic trajectory: segment length, s (0.04)"
    )
    sp.add_argument(
        "--seed",
        type=int,
        help="synthetic trajectory: seed of its random phases and frequencies (default 0); "
        "with --plan SCENARIO: the plan's seed (default the scenario's)",
    )
    sp.add_argument(
        "--amplitude",
        type=float,
        default=30.0,
        help="synthetic trajectory: largest joint excursion from home, degrees (default 30)",
    )
    sp.add_argument(
        "--scene",
        metavar="SCENARIO.toml",
        help="synthetic trajectory: the cell it runs in; its arm and obstacles check the "
        "motion before anything is sent (default on sim: the arm alone, with no obstacles; "
        "required on a real port)",
    )
    sp.add_argument(
        "--record", metavar="FILE.rrd", help="record the board's telemetry into a Rerun file"
    )
    sp.add_argument(
        "--plan",
        metavar="SCENARIO.toml|RUN.json",
        help="a scenario to plan, or a line of `esaco plan --json` ('-': stdin): stream its "
        "verified motion (approach, path, return) and check what the board executed",
    )
    sp.add_argument("--algorithm", "-a", metavar="NAME", help="with --plan SCENARIO: the planner")
    sp = hsub.add_parser("sim", help="run a simulated Uno; print its pty; Ctrl-C to end")
    sp.add_argument("--firmware", help="ELF to run (default: firmware/, built if needed)")
    p.set_defaults(run=run)


def _fail(message: str) -> int:
    print(f"esaco hil: {message}", file=sys.stderr)
    return 1


def run(args: argparse.Namespace) -> int:
    # imported here so that `esaco plan` does not pay for pyserial and the link
    from hil.board import BoardError
    from hil.link import LinkError
    from hil.protocol import ProtocolError
    from hil.sim import SimError

    try:
        return COMMANDS[args.hil_command](args)
    except (LinkError, BoardError, SimError, ProtocolError, OSError) as e:
        return _fail(str(e))


def cmd_selftest(args) -> int:
    from hil.selftest import run_selftest

    print(f"esaco hil selftest on {args.port}")
    start = time.monotonic()
    with _raise_on_signals():  # the check under way STOPs the board as the exception leaves it
        results = run_selftest(args.port)
    passed = sum(r.passed for r in results)
    ok = passed == len(results)
    print(
        f"{'PASS' if ok else 'FAIL'}: {passed}/{len(results)} checks passed "
        f"in {time.monotonic() - start:.1f} s"
    )
    return 0 if ok else 1


def _with_board(port: str, fn):
    from hil.rig import Rig

    with Rig(port) as rig, rig.connect() as board:
        return fn(rig, board)


def cmd_hello(args) -> int:
    from hil.link import describe_reset

    def show(rig, b):
        h, st = b.hello, b.status()
        print(f"port        {rig.port}{' (simulated Uno)' if rig.is_sim else ''}")
        print(f"protocol    {h.version}")
        print(f"build       {h.build_id:08x}")
        print(f"reset cause {describe_reset(h.reset_cause)} (0x{h.reset_cause:02x})")
        print(f"queue       {h.queue_depth} segments, window {h.rx_window} frames")
        print(f"limits crc  {h.limits_crc:04x}")
        print(f"state       {st.state_name}, last error {st.error_name}")
        since = " (since the reset that opening the port causes)" if h.reason == 0 else ""
        print(f"uptime      {st.uptime_ms} ms{since}")
        if rig.is_sim:
            print("lcd         |" + "|\n            |".join(rig.uno.lcd()) + "|")
        return 0

    return _with_board(args.port, show)


def cmd_ports(args) -> int:
    from serial.tools import list_ports

    print(f"{'sim':<16} the simulated Uno: the firmware in simavr (the default --port)")
    found = sorted(list_ports.comports(), key=lambda p: p.device)
    # built-in UARTs with no device behind them (/dev/ttyS*, description "n/a") are no board
    real = [p for p in found if not (p.description == "n/a" and p.hwid == "n/a")]
    for p in real:
        print(f"{p.device:<16} {p.description}" + (f"  [{p.hwid}]" if p.hwid != "n/a" else ""))
    if not real:
        print(
            "no board found: plug in an Uno by USB; it appears as /dev/ttyACM0 (or /dev/ttyUSB0 "
            "with a CH340 clone). On Linux your user needs the dialout group "
            "(sudo usermod -aG dialout $USER, then log in again). Flash it with "
            "`make -C firmware upload PORT=/dev/ttyACM0`, then pass --port /dev/ttyACM0."
        )
    if len(found) > len(real):
        print(f"({len(found) - len(real)} built-in serial ports without a device not listed)")
    return 0


class _ProgressLine:
    """The stream's progress on stderr: one line rewritten in place on a terminal, a line a
    second otherwise."""

    def __init__(self, stream=None):
        # sys.stderr when the line is made, not when this module was imported: a test's
        # captured stream is another object by then
        self.stream = sys.stderr if stream is None else stream
        self.tty = self.stream.isatty()
        self.last = 0.0
        self.shown = False

    def __call__(self, pr) -> None:
        now = time.monotonic()
        done = pr.executed >= pr.total
        if not self.tty and now - self.last < 1.0 and not done:
            return
        self.last = now
        text = (
            f"sent {pr.sent}/{pr.total}, executed {pr.executed}, {pr.state}; "
            f"link {pr.link_quality:.0%} ({pr.resends} resends, {pr.naks} NAKs)"
        )
        self.stream.write(("\r" + text + "\x1b[K") if self.tty else text + "\n")
        self.stream.flush()
        self.shown = True

    def end(self) -> None:
        if self.tty and self.shown:
            self.stream.write("\n")
            self.stream.flush()


class Refused(Exception):
    """Nothing may be streamed for this plan (exit 1); the message is one line."""


class BadPlanInput(Exception):
    """The --plan input cannot be read as a scenario or an `esaco plan --json` run (exit 2)."""


def plan_motion(source: str, algorithm: str | None = None, seed: int | None = None):
    """(scenario, Motion) for `--plan`: a scenario file is planned by core.pipeline.run; a run of
    `esaco plan --json` has its joint trajectory verified by the same pipeline stage. Raises
    `Refused` (a failed or point-only plan, a refused motion) or `BadPlanInput`."""
    import json

    from core import pipeline
    from core.interfaces import ArmTrajectory
    from esaco_tui.cli_common import CliError, load_scenario

    def scenario_at(path: str):
        try:
            return load_scenario(path)
        except CliError as e:
            raise BadPlanInput(str(e)) from None

    if source != "-" and source.endswith(".toml"):
        s = scenario_at(source)
        if algorithm:
            s = s.with_planner(algorithm=algorithm)
        pr = pipeline.run(s, seed=seed)
        motion, why = pipeline.sendable(pr)
        if motion is None:
            raise Refused(f"{source}: {why}")
        return s, motion, pr.trajectory
    try:
        text = sys.stdin.readline() if source == "-" else open(source).readline()
    except OSError as e:
        raise BadPlanInput(f"cannot read {source}: {e.strerror}") from None
    try:
        run = json.loads(text)
        if not isinstance(run, dict):
            raise ValueError("not a JSON object")
    except ValueError as e:
        raise BadPlanInput(f"{source}: not a line of esaco plan --json ({e})") from None
    if run.get("success") is not True:
        raise Refused(
            f"{source}: the plan did not succeed ({run.get('message', 'no message')}): "
            "nothing to send"
        )
    if run.get("joint_trajectory") is None:
        raise Refused(
            f"{source}: the plan is for the gripper point only (no joint_trajectory: no arm "
            'stage, or [arm] preset = "none"): nothing to send'
        )
    if "scenario_file" not in run:
        raise BadPlanInput(
            f"{source}: scenario_file: missing (write the run with esaco plan --json)"
        )
    s = scenario_at(run["scenario_file"])
    try:
        traj = ArmTrajectory.from_json(run["joint_trajectory"])
    except (KeyError, TypeError, ValueError) as e:
        raise BadPlanInput(f"{source}: joint_trajectory: {e}") from None
    motion, why, _ = pipeline.motion_for(s, traj)
    if motion is None:
        raise Refused(f"{source}: {why}")
    return s, motion, traj


# The floor the arm stands on, in its base frame (metres): what a test motion is checked against
# when no cell is named. Its top is level with the base plate (z = 0); it stops FLOOR_HOLE_M
# short of the base's cylinder all round, since the base stands on it and would touch it. The
# least clearance of a test motion is then at most FLOOR_HOLE_M (the base to the floor's edge),
# and less where a link comes nearer the floor.
FLOOR_HALF_M = 2.0
FLOOR_THICK_M = 0.05
FLOOR_HOLE_M = 0.10


def arm_on_its_floor(arm):
    """The scene of a test motion when none is given (`esaco hil stream` on sim): `arm` (the
    default, the paper's Table 3 arm) above the floor it stands on, nothing else around it. The
    check then holds the motion to the arm's ranges, the board's limits and the floor; a cell's
    own obstacles come only with --scene."""
    from core.scenario import ArmConfig, Box, Pose, Scenario, Workspace

    h, z0 = FLOOR_HALF_M, -FLOOR_THICK_M
    r = arm.base_radius + FLOOR_HOLE_M
    floor = (
        Box("floor (+x)", (r, -h, z0), (h, h, 0.0)),
        Box("floor (-x)", (-h, -h, z0), (-r, h, 0.0)),
        Box("floor (+y)", (-r, r, z0), (r, h, 0.0)),
        Box("floor (-y)", (-r, -h, z0), (r, -r, 0.0)),
    )
    return Scenario(
        name="the arm on its floor",
        workspace=Workspace((-h, -h, z0), (h, h, h), 0.01, 0.0, origin_in_base=(0.0, 0.0, 0.0)),
        start=Pose((0.0, 0.0, 0.1)),
        goal=Pose((0.0, 0.0, 0.1)),
        obstacles=floor,
        arm=ArmConfig(),
        units="m",
    )


def verified_test_motion(args, synthetic_trajectory):
    """(scenario, Motion, ArmTrajectory, what it was checked against) for the synthetic test
    motion: the same verification as a plan's motion (`core.pipeline.motion_for`: the board's
    ranges and speeds, the whole-arm check against the scene's obstacles at every sample and
    between them). Raises `Refused` (the motion does not pass, or a real port without --scene)
    or `BadPlanInput` (the scene cannot be read)."""
    import numpy as np

    from core import pipeline
    from core.arm import pipeline as arm_pipeline
    from core.arm.preset import load_preset
    from core.interfaces import ArmTrajectory
    from core.scenario import ArmConfig
    from esaco_tui.cli_common import CliError, load_scenario

    if args.scene:
        try:
            scenario = load_scenario(args.scene)
        except CliError as e:
            raise BadPlanInput(str(e)) from None
        where = args.scene
        arm = arm_pipeline.arm_of(scenario)
        if arm is None:
            raise Refused(f'{where}: the scene has no arm ([arm] preset = "none"): nothing moves')
    elif args.port == "sim":
        arm = load_preset(ArmConfig().preset)
        scenario = arm_on_its_floor(arm)
        where = "the arm on its floor (no --scene: no other obstacle)"
    else:
        raise Refused(
            f"a test motion on {args.port} moves a real arm: name the cell it runs in with "
            "--scene SCENARIO.toml, so that it is checked against it before it is sent"
        )
    t, q = synthetic_trajectory(
        args.duration,
        args.dt,
        amplitude_deg=args.amplitude,
        seed=args.seed or 0,
        home_deg=np.degrees(arm.home),
    )
    traj = ArmTrajectory(t, np.radians(q))
    motion, why, _ = pipeline.motion_for(scenario, traj)
    if motion is None:
        raise Refused(f"the test motion ({where}): {why}")
    return scenario, motion, traj, where


def motion_from_pose(board, scenario, motion, trajectory):
    """The motion to arm and stream on `board`: `motion` when the board's pose is unknown (the
    pulses start at the motion's first sample) or already there; else the same trajectory with
    its approach planned and verified from where the board stands, so that ARM moves nothing
    (its straight ramp would be unchecked). Raises `Refused` when no such motion passes."""
    import numpy as np

    from core import pipeline
    from hil.board import known_pose, motion_samples, ramps_to

    pose = known_pose(board)
    if not ramps_to(pose, motion_samples(motion)[1][0]):
        return motion
    where = ", ".join(f"{v:.1f}" for v in pose)
    again, why, _ = pipeline.motion_for(scenario, trajectory, current=np.radians(pose))
    if again is None:
        raise Refused(f"the board stands at ({where}) deg: from there {why}")
    print(f"the board stands at ({where}) deg: approach planned and verified from there")
    return again


def cmd_stream(args) -> int:
    from hil.board import motion_samples, stream_motion, synthetic_trajectory

    scenario = motion = planned = None
    if args.plan and args.scene:
        print(
            "esaco hil: --scene is the cell of the synthetic test motion; a --plan's scenario "
            "is its own",
            file=sys.stderr,
        )
        return 2
    if not args.plan and (args.duration <= 0 or args.dt <= 0.001):
        return _fail("--duration must be > 0 and --dt > 0.001")
    try:
        if args.plan:
            scenario, motion, planned = plan_motion(args.plan, args.algorithm, args.seed)
            said = (
                f"motion verified: {motion.approach_duration:.3f} s approach, "
                f"{motion.path_duration:.3f} s path, {motion.return_duration:.3f} s return"
            )
        else:
            scenario, motion, planned, where = verified_test_motion(args, synthetic_trajectory)
            said = f"test motion verified against {where}: {motion.path_duration:.3f} s"
    except BadPlanInput as e:
        if str(e):  # (a scenario's own errors are printed by load_scenario, one per line)
            print(f"esaco hil: {e}", file=sys.stderr)
        return 2
    except Refused as e:
        return _fail(str(e))
    t, q = motion_samples(motion)
    print(
        f"{said}; least clearance {motion.min_clearance * 100:.3f} cm"
        + (f"; slowed x{motion.stretch:.3f} for the board" if motion.stretch > 1 else "")
    )

    recorder = None
    if getattr(args, "record", None):
        from core.recording import Recorder, RecordingError

        try:
            recorder = Recorder(args.record, name=f"esaco hil stream {args.port}")
        except RecordingError as e:
            print(f"esaco hil: --record {e}", file=sys.stderr)
            return 2

    from hil.link import raise_thread_priority

    raise_thread_priority()  # this thread runs the Ctrl-C/SIGTERM handler that sends STOP
    line = _ProgressLine()

    def go(rig, b):
        nonlocal motion, t, q
        try:  # a board that stands elsewhere gets a verified approach, not ARM's unchecked ramp
            motion = motion_from_pose(b, scenario, motion, planned)
        except Refused as e:
            return _fail(str(e))
        t, q = motion_samples(motion)
        with _stop_on_signals(b):
            try:
                b.arm(q[0], 45.0)
                c0 = rig.cycle()
                starts: list[int] = []
                if recorder is None:
                    rep = stream_motion(
                        b, motion, progress=line, on_part=lambda _: starts.append(rig.cycle())
                    )
                else:
                    rep = _stream_recorded(rig, b, t, q, recorder, args.seed or 0, line)
            except KeyboardInterrupt as e:
                line.end()
                return _report_stop(b, e)
            line.end()
            st = b.status()
        print(
            f"streamed {rep.segments} segments ({rep.duration_s:.2f} s of motion), all sent in "
            f"{rep.wall_s:.2f} s; resends {rep.resends}, NAKs {rep.naks}, "
            f"link quality {rep.link_quality:.0%}"
        )
        print(
            f"board: {st.state_name}, executed {st.segments_executed}, "
            f"queued {st.segments_queued}, bad frames {st.bad_crc}, last error {st.error_name}"
        )
        if rig.is_sim:
            ex = executed_on_sim(rig, scenario, motion, c0, paused=recorder is None, starts=starts)
            for text in ex.lines():
                print(text)
            return 0 if ex.ok else 1
        return 0

    try:
        return _with_board(args.port, go)
    finally:
        if recorder is not None:
            recorder.close()


class _Terminated(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C (exit 143)."""


class _HungUp(KeyboardInterrupt):
    """SIGHUP (the terminal closed, ssh dropped), handled like Ctrl-C (exit 129)."""


EXIT_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _raised_for(signum: int) -> KeyboardInterrupt:
    if signum == signal.SIGTERM:
        return _Terminated()
    if signum == signal.SIGHUP:
        return _HungUp()
    return KeyboardInterrupt()


class _raise_on_signals:
    """SIGTERM and SIGHUP raise like Ctrl-C does, so that what runs unwinds (and STOPs)."""

    def __init__(self):
        self.old = {}

    def _handler(self, signum, frame):
        raise _raised_for(signum)

    def __enter__(self):
        for sig in EXIT_SIGNALS[1:]:
            self.old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self.old.items():
            signal.signal(sig, old)


class _stop_on_signals:
    """While the arm may move: Ctrl-C (SIGINT), SIGTERM and SIGHUP write the STOP byte from the
    signal handler itself, before anything else runs, then raise KeyboardInterrupt so the
    command reports and exits."""

    def __init__(self, board):
        self.board = board
        self.old = {}

    def _handler(self, signum, frame):
        try:
            self.board.link.send_stop()
        except Exception:  # noqa: BLE001 - the port is gone: nothing more can be sent
            pass
        raise _raised_for(signum)

    def __enter__(self):
        for sig in EXIT_SIGNALS:
            self.old[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc):
        for sig, old in self.old.items():
            signal.signal(sig, old)


def _report_stop(b, e: BaseException) -> int:
    """After Ctrl-C/SIGTERM: STOP again (idempotent; the handler sent it already), say what the
    board reports, exit 130 (143 for SIGTERM)."""
    from hil.link import LinkError

    b.stop()
    why = {_Terminated: "SIGTERM", _HungUp: "SIGHUP"}.get(type(e), "Ctrl-C")
    try:
        st = b.status()
        said = f"board {st.state_name} ({st.error_name}), executed {st.segments_executed}"
    except LinkError as err:
        said = f"no STATUS after it: {err}"
    try:
        print(f"esaco hil: {why}: STOP sent; {said}", file=sys.stderr)
    except OSError:  # the terminal is gone (SIGHUP): the STOP is what counts
        pass
    return {_Terminated: 143, _HungUp: 129}.get(type(e), 130)


def _stream_recorded(rig, b, t, q, rec, seed: int, progress=None):
    """Stream, recording the telemetry (core.recording): every STATUS as it arrives (queue fill,
    link counters), the commanded angles, events, and on the simulated Uno the angles recovered
    from the measured servo pulses. Time: seconds since ARM, in emulated time on the sim, host
    time on a real board."""
    import numpy as np

    from core.recording import BoardTelemetry
    from hil import measure
    from hil.sim import F_CPU_HZ

    run = rec.new_run("board", seed)
    c0, h0 = rig.cycle(), time.monotonic()

    def now() -> float:
        if rig.is_sim:
            return (rig.cycle() - c0) / F_CPU_HZ
        return time.monotonic() - h0

    rec.event(run, 0.0, f"ARMED on {rig.name}")
    t_start = now()
    try:
        report = b.stream(t, q, 45.0, wait=False, progress=progress)
        deadline = time.monotonic() + float(t[-1] - t[0]) + 10
        while True:
            st = b.status()
            s = b.link.stats
            counters = {"resends": s.resends, "naks": st.naks, "bad_frames": st.bad_crc}
            rec.status(run, now(), st.queue_fill, counters)
            if st.state_name == "IDLE" and st.queue_fill == 0:
                break
            if st.state_name not in ("MOVING", "IDLE") or time.monotonic() > deadline:
                rec.event(run, now(), f"ended in {st.state_name} ({st.error_name})", "ERROR")
                break
            time.sleep(0.05)
        rec.event(run, now(), f"done: {report.segments} segments, {report.resends} resends")
    except BaseException as e:
        if isinstance(e, KeyboardInterrupt):
            b.stop()
            rec.event(run, now(), "STOP (Ctrl-C)", "WARN")
        else:
            rec.event(run, now(), f"{type(e).__name__}: {e}", "ERROR")
        raise
    finally:
        tm = {"commanded_t_s": t_start + (t - t[0]), "commanded_deg": np.asarray(q)}
        if rig.is_sim and rig.uno.running:
            frames = measure.servo_frames(rig.uno, since=c0)
            tm["measured_t_s"] = (frames.start - c0) / F_CPU_HZ
            tm["measured_deg"] = frames.angles_deg()
        rec.telemetry(run, BoardTelemetry(**tm))
    return report


def executed_on_sim(rig, scenario, motion, since: int, paused: bool = True, starts=None):
    """What the simulated board executed (the servo pulses since `since`, turned back into angles
    with the actuator profile), checked against the scene (core.arm.executed)."""
    from core.arm import actuators
    from core.arm.executed import angles_from_pulses, check_executed
    from hil import measure
    from hil.sim import F_CPU_HZ

    frames = measure.servo_frames(rig.uno, since=since)
    profile = actuators.load_profile(motion.profile)
    q = angles_from_pulses(profile, frames.width_us)
    t = (frames.start - frames.start[0]) / F_CPU_HZ
    at = None if not starts else [(c - frames.start[0]) / F_CPU_HZ for c in starts]
    period = measure.FRAME_CYCLES / F_CPU_HZ
    return check_executed(scenario, motion, t, q, period, paused=paused, starts=at)


def cmd_sim(args) -> int:
    from hil.sim import SimulatedUno, firmware_elf, firmware_pin_map

    elf = args.firmware or firmware_elf()
    with SimulatedUno(elf, firmware_pin_map()) as uno:
        print(f"simulated Uno running {elf}")
        print(f"serial port: {uno.port}   (opening it resets the chip, as on an Uno)")
        print("Ctrl-C to stop")
        sys.stdout.flush()
        try:
            while uno.running:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
    return 0


COMMANDS = {
    "selftest": cmd_selftest,
    "hello": cmd_hello,
    "ports": cmd_ports,
    "stream": cmd_stream,
    "sim": cmd_sim,
}
