"""The kernels compiled ahead of time, for the processes where loading numba is most of the work.

`python -m core.aot` (`./dev.sh setup` runs it with --if-missing) compiles every kernel of
core.kernels.ENTRY, with the signatures the planners call it with, into one extension module
(numba's ahead-of-time compiler, numba.pycc, from the very functions the JIT compiles), and
writes it with a manifest to core/__pycache__/aot/ (ESACO_AOT_DIR elsewhere). core.jit uses it in the processes that ask
(the planning child of a cold `esaco plan`): a few milliseconds to import, against 0.5-0.6 s for
numba and its first cached kernel.

The manifest holds the key the module was built for: a hash of the kernels' sources (the five
kernel modules, core.jit, core.kernels' list of them and this one), numba's version, numpy's,
Python's and the machine's architecture. A module whose key is not the current one is never loaded (the JIT runs, as
without it) and --if-missing builds it again. pycc compiles for the architecture's generic CPU,
so the module is the same on any machine of the architecture.

numba marks pycc as deprecated (a replacement is planned, with no date). Should a numba release
drop it, the build says so in one line, `./dev.sh setup` goes on, and every process plans on the
JIT as before; tests/unit/test_aot.py then fails, to say so in CI.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

from core.jit import KERNEL_SOURCES

NAME = "esaco_kernels"
HERE = Path(__file__).resolve().parent
# The kernel modules (those whose JIT cache is one entry too, core.jit), then this builder and
# the list of kernels the module exports (core.kernels.ENTRY).
SOURCES = (*KERNEL_SOURCES, "aot.py", "kernels.py")
# Scenes whose runs give the signatures (beside core.planners.warm_up's tiny one): the paper's.
SCENES = ("paper-3-obstacles.toml", "paper-scenario-1.toml")


def folder() -> Path:
    """Where the module and its manifest live: ESACO_AOT_DIR, else core/__pycache__/aot/."""
    return Path(os.environ.get("ESACO_AOT_DIR") or HERE / "__pycache__" / "aot")


def key() -> str:
    """What the module depends on (see the module's text), without importing numba."""
    import numpy

    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (HERE / name).read_bytes() + b"\0")
    spec = importlib.util.find_spec("numba")  # a top-level name: found, not imported
    if spec is None or spec.origin is None:
        return ""
    h.update((Path(spec.origin).parent / "_version.py").read_bytes())
    h.update(f"{numpy.__version__}\0{sys.version}\0{platform.machine()}".encode())
    return h.hexdigest()[:32]


def load():
    """(module, manifest) of the built kernels if they are built for the current key, else None."""
    d = folder()
    try:
        manifest = json.loads((d / "manifest.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(manifest, dict) or manifest.get("key") != key():
        return None
    spec = importlib.util.spec_from_file_location(NAME, d / str(manifest.get("file")))
    if spec is None or spec.loader is None:
        return None
    try:
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    except (ImportError, OSError):
        return None
    return module, manifest


def stale() -> bool:
    """Whether a module is built but for other sources (or another numba, numpy, Python)."""
    try:
        manifest = json.loads((folder() / "manifest.json").read_text())
    except (OSError, ValueError):
        return False
    return not isinstance(manifest, dict) or manifest.get("key") != key()


def _spec(args) -> list | None:
    """The manifest's form of a signature's argument types (core.jit._checker), or None for a
    signature with a type it does not check (then that signature is not built)."""
    from numba.core import types

    out = []
    for t in args:
        if isinstance(t, types.Array):
            if not t.aligned or not isinstance(
                t.dtype, (types.Integer, types.Float, types.Boolean)
            ):
                return None
            out.append(["array", str(t.dtype), t.ndim, t.layout, not t.mutable])
        elif isinstance(t, (types.Integer, types.Float, types.Boolean)):
            out.append(["scalar", str(t)])
        else:
            return None
    return out


def _signatures() -> dict:
    """{"module.function": [signature, ...]} of every kernel of core.kernels.ENTRY, from runs of
    the warm-up scene and the paper's scenes with each colony planner."""
    from core import jit, kernels, pipeline, planners, scenario

    if jit.mode() != "jit":
        raise RuntimeError("the ahead-of-time kernels are built in a process on the JIT")
    planners.warm_up()
    root = HERE.parent / "scenarios"
    for name in SCENES:
        s = scenario.load(root / name)
        for algorithm in ("aco", "eaco", "esaco"):
            pipeline.plan_half(s, algorithm=algorithm, seed=1, arm_stage=False)
        # the paper's own final smoothing (shortcuts and B-spline) has a kernel of its own
        paper = dataclasses.replace(s, planner=dataclasses.replace(s.planner, final="paper"))
        pipeline.plan_half(paper, algorithm="esaco", seed=1, arm_stage=False)
    out = {}
    for full in kernels.ENTRY:
        mod_name, name = full.rsplit(".", 1)
        disp = getattr(importlib.import_module(mod_name), name, None)
        if disp is None or not hasattr(disp, "overloads"):
            continue
        out[full] = (disp, [c.signature for c in disp.overloads.values()])
    return out


def build() -> tuple[Path, int]:
    """Compile the module and write it with its manifest (atomically): (its path, how many
    signatures it holds)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's deprecation notice: the module's text says it
        from numba.pycc import CC

    want = key()
    exports: dict[str, list] = {}
    tmp = Path(tempfile.mkdtemp(prefix="esaco-aot-"))
    try:
        cc = CC(NAME)
        cc.output_dir = str(tmp)
        cc.verbose = False
        for full, (disp, sigs) in _signatures().items():
            py = disp.py_func
            for i, sig in enumerate(sigs):
                spec = _spec(sig.args)
                if spec is None:
                    continue
                export = f"{full.replace('.', '__')}__{i}"
                cc.export(export, sig)(py)
                exports.setdefault(f"{py.__module__}.{py.__qualname__}", []).append([export, spec])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            cc.compile()
        built = next(tmp.glob(f"{NAME}*"))
        d = folder()
        d.mkdir(parents=True, exist_ok=True)
        target = d / f"{NAME}-{want[:12]}{built.name[len(NAME) :]}"
        shutil.move(str(built), target.with_suffix(".part"))
        os.replace(target.with_suffix(".part"), target)
        manifest = {"key": want, "file": target.name, "exports": exports}
        part = d / "manifest.json.part"
        part.write_text(json.dumps(manifest, indent=1))
        os.replace(part, d / "manifest.json")
        for old in d.glob(f"{NAME}-*"):
            if old != target:
                old.unlink(missing_ok=True)
        return target, sum(len(v) for v in exports.values())
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv: list[str] | None = None) -> int:
    """`python -m core.aot [--if-missing]`: build the module (only when its key changed)."""
    argv = sys.argv[1:] if argv is None else argv
    if "--if-missing" in argv and load() is not None:
        return 0
    os.environ["ESACO_KERNELS"] = "jit"  # built from numba's own kernels, whatever the shell says
    print("compiling the kernels ahead of time (once per machine and source)...", file=sys.stderr)
    t0 = time.perf_counter()
    try:
        path, n = build()
    except Exception as e:  # noqa: BLE001 - one line: setup goes on, plans run on the JIT
        print(
            f"core.aot: not built ({type(e).__name__}: {e}); plans use numba's JIT", file=sys.stderr
        )
        return 1
    print(
        f"{n} kernels compiled ahead of time in {time.perf_counter() - t0:.0f} s: {path}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
