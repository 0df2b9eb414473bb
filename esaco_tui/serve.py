"""`esaco serve`: a warm planning server, so `esaco plan` answers in well under a second.

A plan on the paper scene is about 0.1 s of planner and 0.5 s of arm stage, but a new process
first pays about 1.5 s to import numba (and load its compiled kernels), scipy, toppra, pinocchio
and fcl (docs/benchmarks.md). `esaco serve` pays that once: it imports everything, plans one
scene to warm every cache and first-use cost, and then waits on a Unix socket. `esaco plan`
looks for a server built from the same code; when one answers it hands over its argument list,
its working folder, its environment and its own stdin/stdout/stderr (the file descriptors
themselves, passed with SCM_RIGHTS), and the server forks a child that runs the very same
`esaco plan` in-process on them: same code, same output, same terminal, same exit status. The
parent never plans, so nothing one run leaves in memory reaches the next: every run starts from
the warm state the server had after its warm-up (the same idea as a zygote or Python's own
`multiprocessing` forkserver, which also passes descriptors this way; neither serves a command
line, hence this small module).

When no server runs (or it was started from other sources, another interpreter or other
NUMBA_*/PYTHON* variables), `esaco plan` plans in its own process as before, and then starts a
server in the background for the next commands (as a build tool's daemon does): the server only
makes things faster. A server started so exits after 30 minutes nobody used it.
`ESACO_SERVER=manual` uses a running server but never starts one; `ESACO_SERVER=off` (or
`--no-server`) never uses one. One server runs per key: it holds a lock beside its socket from
before its warm-up until it exits, so two commands that start one at once leave one server.

The socket lives in a folder only its user can open (`$XDG_RUNTIME_DIR/esaco`, else
`/tmp/esaco-UID`, mode 0700; `ESACO_SERVER_DIR` overrides; a client talks only to a socket
whose folder and file are its user's and that folder closed to others, and to a server that
SO_PEERCRED says runs as its user), named after a key of everything the
warm state depends on: the interpreter, the source files of core/, esaco_tui/ and hil/ (path,
size, modification time), and the environment variables read at import. A server whose key no
longer matches the sources is not found, and exits at its next request or idle check.

Protocol (one connection per command, JSON lines): the client sends
`{"argv": [...], "cwd": "...", "env": {...}}` with fds 0, 1, 2 attached; the server answers
`{"pid": N}` (the child, so the client can forward Ctrl-C and SIGTERM to it) and, when the child
ends, `{"exit": code}`. A child killed by a signal is reported as 128 + the signal's number.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import signal
import socket
import stat
import struct
import sys
import time
from pathlib import Path

# The commands a server runs for its clients: those whose cost is imports and first use. Others
# (`check` is already light; `hil` owns a serial port; `bench` forks its own workers) run in the
# client's own process.
SERVED = ("plan",)
IDLE_EXIT_S = 3600.0  # a server nobody used for this long exits (`esaco serve --idle`)
AUTO_IDLE_S = 1800.0  # the same, for a server `esaco plan` started on its own
CONNECT_TIMEOUT_S = 0.5
# Environment variables read when modules are imported: the warm state depends on them.
IMPORT_ENV = ("NUMBA_", "PYTHON", "OMP_", "MKL_", "OPENBLAS_")
PACKAGES = ("core", "esaco_tui", "hil")
MAX_HEADER = 1 << 20  # bytes: argv + cwd + environment


_LOCK_FD: int | None = None  # the running server's lock (see `serve`)


class ServeError(RuntimeError):
    """The server cannot start or answer; a one-line message."""


def root() -> Path:
    return Path(__file__).resolve().parents[1]


def server_key(env: dict[str, str] | None = None) -> str:
    """A key of every input the server's warm state depends on (see the module's docstring)."""
    env = os.environ if env is None else env
    h = hashlib.sha256()
    h.update(sys.executable.encode())
    h.update(sys.version.encode())
    for k in sorted(env):
        if k.startswith(IMPORT_ENV):
            h.update(f"{k}={env[k]}\0".encode())
    base = root()
    for pkg in PACKAGES:
        for dirpath, dirnames, filenames in os.walk(base / pkg):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for f in sorted(filenames):
                if f.endswith((".py", ".toml", ".csv", ".urdf")):
                    p = os.path.join(dirpath, f)
                    st = os.stat(p)
                    h.update(f"{os.path.relpath(p, base)}:{st.st_size}:{st.st_mtime_ns}\0".encode())
    return h.hexdigest()[:16]


def socket_dir() -> Path:
    if os.environ.get("ESACO_SERVER_DIR"):
        return Path(os.environ["ESACO_SERVER_DIR"])
    run = os.environ.get("XDG_RUNTIME_DIR")
    return Path(run) / "esaco" if run else Path(f"/tmp/esaco-{os.getuid()}")


def socket_path(key: str | None = None) -> Path:
    return socket_dir() / f"serve-{key or server_key()}.sock"


def mode() -> str:
    """ESACO_SERVER: "off" never uses a server, "manual" uses a running one but never starts
    one, anything else (the default, "auto") also starts one when none runs."""
    v = os.environ.get("ESACO_SERVER", "").strip().lower()
    if v in ("off", "0", "no", "false"):
        return "off"
    return "manual" if v == "manual" else "auto"


def disabled() -> bool:
    return mode() == "off"


def start_in_background(argv: list[str]) -> bool:
    """After `esaco ARGV` ran in its own process (no server answered): start a server for the
    next commands and return at once (its warm-up, about 1.5 s of one core, runs while the user
    reads the output). Whether one was started. Nothing is started for a command a server does
    not run, with `--no-server`, with ESACO_SERVER=off or manual, or where the socket folder is
    not this user's alone."""
    if not argv or argv[0] not in SERVED or "--no-server" in argv or mode() != "auto":
        return False
    return _spawn(AUTO_IDLE_S) is not None


def _spawn(idle_exit_s: float):
    """`esaco serve --idle S` in a new interpreter and its own session, logging beside its
    socket: the Popen, or None when the socket folder is not this user's alone (or no process
    could be started). One way to start a background server, for `start_in_background` and
    `detach`; a second one for the same key exits at once on the first one's lock."""
    path = socket_path()
    try:
        path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not _private(path.parent.stat()):
            return None
        log = os.open(path.with_suffix(".log"), os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o600)
    except OSError:
        return None
    import subprocess

    try:
        # cwd = these sources' root: `-m` then imports exactly the code this command ran
        server = subprocess.Popen(
            [sys.executable, "-m", "esaco_tui.cli", "serve", "--idle", f"{idle_exit_s:g}"],
            cwd=root(),
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=log,
            start_new_session=True,
            close_fds=True,
        )
    except OSError:
        return None
    finally:
        os.close(log)
    # Reaped when it exits while this process lives (the app may outlive a server's idle exit);
    # after this process ends, the system's init reaps it.
    import threading

    threading.Thread(target=server.wait, name="esaco-server-reaper", daemon=True).start()
    return server


def _private(st: os.stat_result) -> bool:
    """Owned by this user, and no one else may enter or read it."""
    return st.st_uid == os.getuid() and not st.st_mode & 0o077


def trusted(path: Path) -> bool:
    """Whether a socket at `path` may be talked to: it and its folder belong to this user, and
    the folder lets no one else in (a client hands over its environment and its terminal)."""
    try:
        d, f = os.stat(path.parent), os.lstat(path)
    except OSError:
        return False
    return _private(d) and f.st_uid == os.getuid() and stat.S_ISSOCK(f.st_mode)


def peer_is_me(sock: socket.socket) -> bool:
    """The process at the other end runs as this user (SO_PEERCRED, Linux)."""
    try:
        creds = sock.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED, struct.calcsize("3i"))
    except (AttributeError, OSError):
        return False
    return struct.unpack("3i", creds)[1] == os.getuid()


def _connect(path: Path, timeout_s: float) -> socket.socket | None:
    """A connection to the server at `path`, only if it is trusted and runs as this user."""
    if not trusted(path):
        return None
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    sock.settimeout(timeout_s)
    try:
        sock.connect(str(path))
    except OSError:
        sock.close()
        return None
    if not peer_is_me(sock):
        sock.close()
        return None
    return sock


# ------------------------------------------------------------------ client


def _recv_line(sock: socket.socket, buf: bytearray) -> dict | None:
    while b"\n" not in buf:
        chunk = sock.recv(4096)
        if not chunk:
            return None
        buf += chunk
    line, _, rest = bytes(buf).partition(b"\n")
    buf[:] = rest
    return json.loads(line)


def _request(sock: socket.socket, what: dict, fds: list[int], buf: bytearray) -> dict | None:
    """Send a command or worker request (with this process's folder and environment, `fds`
    attached) and return the server's first answer, or None (a stale socket, a server gone)."""
    header = json.dumps({**what, "cwd": os.getcwd(), "env": dict(os.environ)})
    try:
        socket.send_fds(sock, [header.encode() + b"\n"], fds)
        return _recv_line(sock, buf)
    except (OSError, ValueError):
        return None


def try_serve(argv: list[str]) -> int | None:
    """Run `esaco ARGV` in a warm server if one answers; its exit status, or None (run here)."""
    if not argv or argv[0] not in SERVED or disabled() or "--no-server" in argv:
        return None
    sock = _connect(socket_path(), CONNECT_TIMEOUT_S)
    if sock is None:
        return None
    buf = bytearray()
    first = _request(sock, {"argv": argv}, [0, 1, 2], buf)
    if first is None or "pid" not in first:
        sock.close()
        return None  # refused (stale key, busy, shutting down) before anything ran
    child = int(first["pid"])

    def forward(signum, _frame):
        try:
            os.kill(child, signum)
        except ProcessLookupError:
            pass

    old = {s: signal.signal(s, forward) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        sock.settimeout(None)
        msg = _recv_line(sock, buf)  # a forwarded signal does not end the wait (PEP 475)
    except (OSError, ValueError):
        msg = None
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        sock.close()
    if msg is None or "exit" not in msg:
        print("esaco: the planning server stopped during the run", file=sys.stderr)
        return 1
    return int(msg["exit"])


def control(command: str) -> dict | None:
    """Ask the server for these sources `status` or `stop`; its answer, or None if none runs."""
    sock = _connect(socket_path(), 5.0)
    if sock is None:
        return None
    try:
        sock.sendall(json.dumps({"control": command}).encode() + b"\n")
        return _recv_line(sock, bytearray())
    except (OSError, ValueError):
        return None
    finally:
        sock.close()


def detach(idle_exit_s: float, timeout_s: float = 300.0) -> int:
    """Start a server in the background (`_spawn`); return once it answers, with its pid, or
    raise ServeError with the log's last line. When another server for these sources is already
    starting, the new one steps aside and that one's pid is returned."""
    path = socket_path()
    log_path = path.with_suffix(".log")
    server = _spawn(idle_exit_s)
    if server is None:
        raise ServeError(f"esaco serve: {path.parent} must belong to you with mode 0700")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        info = control("status") if path.exists() else None
        if info is not None:
            return int(info["pid"])
        time.sleep(0.1)
        if server.returncode is not None:  # it ended (reaped by `_spawn`'s thread)
            try:
                last = (log_path.read_text().strip().splitlines() or [""])[-1]
            except OSError:
                last = ""
            if "already starting or running" not in last:
                raise ServeError(last or f"esaco serve: the server exited ({server.returncode})")
    raise ServeError(f"esaco serve: no answer at {path} within {timeout_s:g} s (log {log_path})")


# ------------------------------------------------------------------ server


def _warm_up(log) -> None:
    """Import and first-use everything `esaco plan` needs, by planning the paper scene once (to
    /dev/null) in this process: kernels, grid and arm mask, toppra, pinocchio, fcl."""
    from core import jit
    from esaco_tui import cli, overlap

    # Its runs are forks of this process, after it planned: a threading layer that survives a
    # fork (core.jit; GNU OpenMP does not).
    jit.fork_safe()
    scene = root() / "scenarios" / "paper-3-obstacles.toml"
    t0 = time.perf_counter()
    if scene.exists():
        saved = os.dup(1)
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, 1)
        try:
            with overlap.in_this_process():  # its libraries here, not in a child's
                cli.run_command(["plan", str(scene), "--json", "--iterations", "5"])
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            os.close(null)
    else:  # an installed copy without the scenarios: the imports alone
        cli.build_parser()
        from core import pipeline, planners  # noqa: F401

        planners.warm_up()
    log(f"warm in {time.perf_counter() - t0:.1f} s")


def _as_client(listener: socket.socket, req: dict, on_sigint) -> None:
    """In a forked child: drop the server's socket and signal handlers, take the client's
    working folder and environment."""
    listener.close()
    if _LOCK_FD is not None:  # the server's lock is the server's: a long app worker must not
        os.close(_LOCK_FD)  # keep the next server from starting
    for s in (signal.SIGTERM, signal.SIGHUP, signal.SIGCHLD):
        signal.signal(s, signal.SIG_DFL)
    signal.signal(signal.SIGINT, on_sigint)
    os.chdir(req["cwd"])
    os.environ.clear()
    os.environ.update(req["env"])


def _child(conn: socket.socket, listener: socket.socket, req: dict, fds: list[int]) -> None:
    """In the forked child: become the client's `esaco` process, run its command, report."""
    code = 70
    try:
        _as_client(listener, req, signal.default_int_handler)  # Ctrl-C -> KeyboardInterrupt
        for target, fd in zip((0, 1, 2), fds, strict=True):
            os.dup2(fd, target)
            os.close(fd)
        sys.stdin = open(0, closefd=False)  # noqa: SIM115 - the client's descriptors, not ours
        sys.stdout = open(1, "w", closefd=False)  # noqa: SIM115
        sys.stderr = open(2, "w", closefd=False)  # noqa: SIM115
        sys.argv = ["esaco", *req["argv"]]
        from esaco_tui import cli

        code = cli.run_command(list(req["argv"]))
    except SystemExit as e:  # argparse's usage errors
        code = e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    except BaseException as e:  # noqa: BLE001 - the client must hear an exit status
        print(
            f"esaco: internal error in the planning server: {type(e).__name__}: {e}",
            file=sys.stderr,
        )
        code = 70
    finally:
        try:
            sys.stdout.flush()
            sys.stderr.flush()
        except OSError:
            pass
        try:
            conn.sendall(json.dumps({"exit": int(code)}).encode() + b"\n")
        except OSError:
            pass
        os._exit(int(code) & 0xFF)


def _receive(conn: socket.socket) -> tuple[dict, list[int]] | None:
    conn.settimeout(5.0)
    data, fds, _flags, _addr = socket.recv_fds(conn, MAX_HEADER, 3)
    buf = bytearray(data)
    while b"\n" not in buf and len(buf) < MAX_HEADER:
        chunk = conn.recv(65536)
        if not chunk:
            break
        buf += chunk
    req = json.loads(bytes(buf).partition(b"\n")[0]) if b"\n" in buf else None
    want = (
        -1 if not isinstance(req, dict) else 0 if "control" in req else 1 if "worker" in req else 3
    )
    if len(fds) != want:
        for fd in fds:
            os.close(fd)
        return None
    return req, fds


def serve(idle_exit_s: float = IDLE_EXIT_S, log=None, ready=None) -> int:
    """Warm up, then serve until idle for `idle_exit_s`, SIGTERM/SIGINT, or stale sources."""
    global _LOCK_FD
    log = log or (lambda line: print(f"esaco serve: {line}", file=sys.stderr, flush=True))
    key = server_key()
    path = socket_path(key)
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not _private(path.parent.stat()):
        raise ServeError(f"esaco serve: {path.parent} must belong to you with mode 0700")
    # One server per key, held until this process exits (children close their copy).
    lock = os.open(path.with_suffix(".lock"), os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(lock)
        raise ServeError(
            f"esaco serve: a server for these sources is already starting or running at {path}"
        ) from None
    _LOCK_FD = lock
    probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        probe.connect(str(path))
        probe.close()
        raise ServeError(f"esaco serve: a server for these sources already runs at {path}")
    except (FileNotFoundError, ConnectionRefusedError):
        probe.close()
        path.unlink(missing_ok=True)
    _warm_up(log)
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    tmp = path.with_suffix(f".{os.getpid()}.tmp")
    tmp.unlink(missing_ok=True)
    listener.bind(str(tmp))
    os.chmod(tmp, 0o600)
    listener.listen(16)
    os.replace(tmp, path)  # appears whole: a client never connects to a half-made server
    mine = os.stat(path).st_ino
    children: dict[int, socket.socket] = {}
    workers: set[int] = set()  # app workers: no status to report, reaped when they end
    stop = False
    served = 0

    def on_signal(_signum, _frame):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    log(f"ready at {path} (key {key}); idle exit after {idle_exit_s:g} s")
    if ready is not None:
        ready(path)
    last = time.monotonic()
    listener.settimeout(1.0)
    try:
        while not stop:
            _reap(children, workers)
            try:
                conn, _ = listener.accept()
            except TimeoutError:
                if time.monotonic() - last > idle_exit_s and not children and not workers:
                    log("idle: exiting")
                    break
                if server_key() != key:
                    log("the sources changed: exiting (start a new server)")
                    break
                continue
            last = time.monotonic()
            if not peer_is_me(conn):  # the folder is 0700: this is defence in depth
                conn.close()
                continue
            try:
                got = _receive(conn)
            except (OSError, ValueError):
                got = None
            if got is None:
                conn.close()
                continue
            req, fds = got
            if "control" in req:
                served_info = {
                    "pid": os.getpid(),
                    "key": key,
                    "served": served,
                    "children": sorted(children),
                    "workers": sorted(workers),
                    "path": str(path),
                }
                if req["control"] == "stop":
                    stop = True
                try:
                    conn.sendall(json.dumps(served_info).encode() + b"\n")
                except OSError:
                    pass
                conn.close()
                continue
            served += 1
            if "worker" in req:  # the terminal app's planning process, forked warm
                pid = os.fork()
                if pid == 0:
                    _worker_child(conn, listener, req, fds[0])
                os.close(fds[0])
                try:
                    conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
                except OSError:
                    pass
                conn.close()
                workers.add(pid)
                continue
            pid = os.fork()
            if pid == 0:
                _child(conn, listener, req, fds)
            for fd in fds:
                os.close(fd)
            try:
                conn.sendall(json.dumps({"pid": pid}).encode() + b"\n")
            except OSError:
                pass
            children[pid] = conn
    finally:
        listener.close()
        try:
            if os.stat(path).st_ino == mine:  # not a newer server's socket
                path.unlink()
        except OSError:
            pass
        _reap(children, workers, block=True)
    return 0


def _worker_child(conn: socket.socket, listener: socket.socket, req: dict, fd: int) -> None:
    """In the forked child: the app's planning process (esaco_tui.data.planning), on `fd`."""
    conn.close()
    code = 0
    try:
        _as_client(listener, req, signal.SIG_IGN)  # the app's Ctrl-C is the app's, not ours
        from esaco_tui.data import planning

        planning.serve_socket(fd, tuple(req["worker"]))
    except BaseException:  # noqa: BLE001 - the app sees the socket close and restarts one
        code = 70
    finally:
        os._exit(code)


def worker(plugins: tuple[str, ...]) -> tuple[socket.socket, int] | None:
    """A warm planning process for the terminal app, forked by the server for these sources:
    (the app's end of its socket, its pid), or None when no server answers."""
    if disabled():
        return None
    sock = _connect(socket_path(), CONNECT_TIMEOUT_S * 4)
    if sock is None:
        return None
    mine, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        first = _request(sock, {"worker": list(plugins)}, [theirs.fileno()], bytearray())
    finally:
        sock.close()
        theirs.close()
    if not first or "pid" not in first:
        mine.close()
        return None
    return mine, int(first["pid"])


def _reap(children: dict[int, socket.socket], workers: set[int], block: bool = False) -> None:
    """Collect ended children; tell the client of a command that died without saying its
    status. App workers report nothing: they are only collected."""
    while children or workers:
        try:
            pid, status = os.waitpid(-1, 0 if block else os.WNOHANG)
        except ChildProcessError:
            children.clear()
            workers.clear()
            return
        if pid == 0:
            return
        workers.discard(pid)
        conn = children.pop(pid, None)
        if conn is None:
            continue
        if os.WIFSIGNALED(status):
            try:  # the child's own report never came: say how it ended
                conn.sendall(json.dumps({"exit": 128 + os.WTERMSIG(status)}).encode() + b"\n")
            except OSError:
                pass
        conn.close()
