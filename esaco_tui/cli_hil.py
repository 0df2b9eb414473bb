"""`esaco hil ...`: talk to a board (the simulated Uno by default, or a serial port).

esaco hil selftest [--port sim|PORT]   the core conformance checks, a pass/fail summary
esaco hil hello    [--port sim|PORT]   open the port, print the board's HELLO and STATUS
esaco hil ports                        list serial ports (pyserial list_ports)
esaco hil stream   [--port sim|PORT] [--duration S] [--dt S] [--seed N]
                                       arm at home and stream a synthetic trajectory
esaco hil stream   --plan RUN.json|-   stream the joint trajectory of an `esaco plan --json`
                                       run (slowed to the board's speed limits if needed)
esaco hil sim      [--firmware ELF]    run a simulated Uno and print its pty until Ctrl-C
"""

from __future__ import annotations

import argparse
import sys
import time


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "hil", help="talk to a board: the simulated Uno (--port sim) or a serial port"
    )
    hsub = p.add_subparsers(dest="hil_command", required=True, metavar="HIL_COMMAND")

    def port_arg(sp):
        sp.add_argument(
            "--port", default="sim", help="'sim' (the simulated Uno, default) or a serial port"
        )

    sp = hsub.add_parser("selftest", help="run the core conformance checks and print a summary")
    port_arg(sp)
    sp = hsub.add_parser("hello", help="connect and print the board's HELLO and STATUS")
    port_arg(sp)
    hsub.add_parser("ports", help="list serial ports")
    sp = hsub.add_parser("stream", help="arm at home and stream a synthetic trajectory")
    port_arg(sp)
    sp.add_argument("--duration", type=float, default=4.0, help="seconds (default 4)")
    sp.add_argument("--dt", type=float, default=0.04, help="segment length in s (default 0.04)")
    sp.add_argument("--seed", type=int, default=0)
    sp.add_argument("--amplitude", type=float, default=30.0, help="degrees (default 30)")
    sp.add_argument(
        "--record", metavar="FILE.rrd", help="record the board's telemetry into a Rerun file"
    )
    sp.add_argument(
        "--plan",
        metavar="RUN.json",
        help="a line of `esaco plan --json` output ('-' for stdin): stream its joint_trajectory",
    )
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
        print(f"uptime      {st.uptime_ms} ms")
        if rig.is_sim:
            print("lcd         |" + "|\n            |".join(rig.uno.lcd()) + "|")
        return 0

    return _with_board(args.port, show)


def cmd_ports(args) -> int:
    from serial.tools import list_ports

    ports = sorted(list_ports.comports(), key=lambda p: p.device)
    if not ports:
        print("no serial ports found (use --port sim for the simulated Uno)")
    for p in ports:
        print(f"{p.device:<16} {p.description}" + (f"  [{p.hwid}]" if p.hwid != "n/a" else ""))
    return 0


def cmd_stream(args) -> int:
    from hil.board import resample, slow_to_limits, synthetic_trajectory, trajectory_from_plan

    if args.plan:
        try:
            text = sys.stdin.readline() if args.plan == "-" else open(args.plan).readline()
        except OSError as e:
            return _fail(f"cannot read {args.plan}: {e.strerror}")
        t, q = trajectory_from_plan(text)
        t, factor = slow_to_limits(t, q)
        if factor > 1.0:
            print(f"slowed by {factor:.3f} to stay within the board's speed limits")
        t, q = resample(t, q, 0.02)
    else:
        if args.duration <= 0 or args.dt <= 0.001:
            return _fail("--duration must be > 0 and --dt > 0.001")
        t, q = synthetic_trajectory(
            args.duration, args.dt, amplitude_deg=args.amplitude, seed=args.seed
        )

    recorder = None
    if getattr(args, "record", None):
        from core.recording import Recorder, RecordingError

        try:
            recorder = Recorder(args.record, name=f"esaco hil stream {args.port}")
        except RecordingError as e:
            print(f"esaco hil: --record {e}", file=sys.stderr)
            return 2

    def go(rig, b):
        b.arm(q[0], 45.0)
        if recorder is None:
            rep = b.stream(t, q, 45.0)
        else:
            rep = _stream_recorded(rig, b, t, q, recorder, args.seed)
        st = b.status()
        print(
            f"streamed {rep.segments} segments ({rep.duration_s:.2f} s of motion), all sent in "
            f"{rep.wall_s:.2f} s; resends {rep.resends}, NAKs {rep.naks}"
        )
        print(
            f"board: {st.state_name}, executed {st.segments_executed}, "
            f"queued {st.segments_queued}, bad frames {st.bad_crc}, last error {st.error_name}"
        )
        return 0

    try:
        return _with_board(args.port, go)
    finally:
        if recorder is not None:
            recorder.close()


def _stream_recorded(rig, b, t, q, rec, seed: int):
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
        report = b.stream(t, q, 45.0, wait=False)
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
