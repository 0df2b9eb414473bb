"""The kernels' decorator and intrinsics: numba's JIT with its on-disk cache, one threading layer.

Every compiled kernel of the project (core.colony, core.smoothing, core.taut, core.geometry_jit,
core.grid_jit) is written in numba's Python and decorated with this module's `njit`, which is
`numba.njit` with one addition: the cache check of `drop_stale_cache` (below). `./dev.sh setup`
compiles them once (`python -m core.kernels`); every later process loads their machine code from
numba's cache (`cache=True`). `prange` is numba's; `fetch_add` and `prefetch` are two LLVM
intrinsics numba lacks. The colony's threading layer is chosen where numba is first loaded
(`_numba`).
"""

from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

# What this process is for, as far as numba's threading layer goes (`fork_safe`), and whether it
# is a fork of a process that had GNU OpenMP running (`_after_fork`).
_FORK_SAFE = False
_OMP_INHERITED = False


def _numba():
    """numba, with the colony's threading layer chosen before its first parallel loop: Intel TBB,
    else GNU OpenMP, else numba's own workqueue layer, in every process that plans.

    The loop launches one short parallel region per iteration (50 on the paper scene, a fraction
    of a millisecond of walking each). GNU OpenMP's workers spin between regions; TBB's sleep.
    On an idle 2-core machine spinning wins a little (ESACO's `runtime_s` 18-19 ms on OpenMP
    against 21-22 ms on TBB, docs/benchmarks.md); beside any other busy process (the terminal
    app drawing its screen, a board's control loop, a build) the spinning worker fights it for
    the core and loses by far more (median `runtime_s` at load 4-6 on 2 cores: 0.129-0.277 s on
    OpenMP, 0.047-0.069 s on TBB, in turn in the same minutes). So TBB first, everywhere: the
    `esaco plan` and the app's planning process run the same loop on the same layer.

    GNU OpenMP cannot run in a child forked after it ran (numba ends such a child). A process
    that forks planning children after planning itself (the fork server of `esaco bench`) calls
    `fork_safe` first and never gets it; a child forked from a process that ran OpenMP anyway
    (no TBB on the machine, or NUMBA_THREADING_LAYER=omp) plans on one thread without a parallel
    region (`parallel_ok`). NUMBA_THREADING_LAYER in the environment wins."""
    import numba

    if not os.environ.get("NUMBA_THREADING_LAYER"):
        if _FORK_SAFE:
            numba.config.THREADING_LAYER = "forksafe"
        else:
            numba.config.THREADING_LAYER = "default"
            numba.config.THREADING_LAYER_PRIORITY = ["tbb", "omp", "workqueue"]
    return numba


def fork_safe() -> None:
    """This process forks children that plan after it planned itself: give it a fork-safe
    threading layer (TBB, else the workqueue; never GNU OpenMP). Must come before its first
    parallel loop (a layer cannot change once running); an error says so when it does not."""
    global _FORK_SAFE
    if _running_layer() == "omp":
        raise RuntimeError("core.jit.fork_safe: numba already runs GNU OpenMP in this process")
    _FORK_SAFE = True
    if "numba" in sys.modules and _running_layer() is None:
        _numba()


def _running_layer() -> str | None:
    """The threading layer numba runs in this process, None before its first parallel loop."""
    npp = sys.modules.get("numba.np.ufunc.parallel")
    if npp is None or not getattr(npp, "_is_initialized", False):
        return None
    return getattr(npp, "_threading_layer", None)


def _after_fork() -> None:
    global _OMP_INHERITED
    if _running_layer() == "omp":
        _OMP_INHERITED = True


os.register_at_fork(after_in_child=_after_fork)


def parallel_ok() -> bool:
    """Whether this process may launch a parallel loop: not in a fork of a process that ran GNU
    OpenMP (numba would end it)."""
    return not _OMP_INHERITED


def njit(*args, **options):
    """`numba.njit`, as `@njit` or `@njit(cache=True, ...)`, its cache folder checked once in
    this process for kernels compiled from other sources (`drop_stale_cache`)."""
    if args and callable(args[0]) and not options:
        return _fresh(_numba().njit(args[0]))
    return lambda f: _fresh(_numba().njit(**options)(f))


# numba's disk cache (`cache=True`) keys each kernel on its own source file's stamp alone: a
# kernel compiled with another module's kernels in it (core.smoothing's call core.geometry_jit's
# segment test, the colony's loop core.jit's atomic counter) is not compiled again when only
# that other module changes, and would go on running its old code. So the cached kernels of these
# modules are one entry, keyed on all their sources together: when any of them changes, all of
# their cached code is dropped (`drop_stale_cache`) before the process loads any of it, and numba
# compiles it afresh (a minute or two, as after an edit to the kernel's own module).
KERNEL_SOURCES = (
    "colony.py",
    "smoothing.py",
    "taut.py",
    "geometry_jit.py",
    "grid_jit.py",
    "jit.py",
)
CACHE_STAMP = "esaco-kernel-sources.key"
_CHECKED: set[str] = set()  # the cache folders checked in this process


def sources_key(folder: Path | None = None) -> str:
    """The hash of KERNEL_SOURCES' contents (in `folder`, by default this package)."""
    folder = Path(__file__).resolve().parent if folder is None else Path(folder)
    h = hashlib.sha256()
    for name in KERNEL_SOURCES:
        h.update(name.encode() + b"\0" + (folder / name).read_bytes() + b"\0")
    return h.hexdigest()[:32]


def drop_stale_cache(folder, key: str) -> list[str]:
    """Remove numba's cached kernels of KERNEL_SOURCES from the cache `folder` unless its stamp
    holds `key`, then write the stamp; the names removed. Other modules' cached code stays."""
    folder = Path(folder)
    stamp = folder / CACHE_STAMP
    try:
        if stamp.read_text() == key:
            return []
    except OSError:
        pass  # no stamp: a cache of unknown sources (or none yet)
    stems = tuple(Path(n).stem + "." for n in KERNEL_SOURCES)
    removed = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        entries = sorted(folder.iterdir())
    except OSError:
        return removed  # numba cannot cache there either: nothing to keep consistent
    for p in entries:
        if p.name.startswith(stems) and p.suffix in (".nbi", ".nbc"):
            try:
                p.unlink()
                removed.append(p.name)
            except OSError:
                pass  # another process dropped it first (or numba could not write there)
    tmp = folder / f".{CACHE_STAMP}.{os.getpid()}"
    try:
        tmp.write_text(key)
        os.replace(tmp, stamp)  # whole or not at all
    except OSError:
        pass
    return removed


def _fresh(dispatcher):
    """`dispatcher`, its cache folder checked once in this process (`drop_stale_cache`) before
    any of its kernels is loaded from it."""
    cache = getattr(dispatcher, "_cache", None)
    folder = getattr(cache, "_cache_path", None)  # numba's FunctionCache; NullCache has none
    if folder is not None and folder not in _CHECKED:
        _CHECKED.add(folder)
        drop_stale_cache(folder, sources_key())
    return dispatcher


_FETCH_ADD = []


def _row_pointer(context, builder, signature, args):
    """The codegen of this module's intrinsics, (array, index): a pointer to array[index], or to
    the first item of the row array[index] of an array of more dimensions."""
    from numba.core import cgutils, types

    aryty, idxty = signature.args
    ary = context.make_array(aryty)(context, builder, args[0])
    i = context.cast(builder, args[1], idxty, types.intp)
    at = [i] + [context.get_constant(types.intp, 0)] * (aryty.ndim - 1)
    return cgutils.get_item_pointer(context, builder, aryty, ary, at)


def _fetch_add():
    """`fetch_add(counter, i)`: adds 1 to counter[i] (a 1-D int64 array) atomically and returns
    the value before, for the compiled kernels (numba has no atomic operations of its own on the
    CPU; this is LLVM's atomicrmw, sequentially consistent). The threads of a parallel loop take
    work items from one counter with it, each item once, every thread's in increasing order."""
    if not _FETCH_ADD:
        _numba()
        from numba.core import types
        from numba.extending import intrinsic

        @intrinsic
        def fetch_add(typingctx, counter, index):
            if not (
                isinstance(counter, types.Array)
                and counter.dtype == types.int64
                and counter.ndim == 1
                and counter.mutable
                and isinstance(index, types.Integer)
            ):
                return None

            def codegen(context, builder, signature, args):
                ptr = _row_pointer(context, builder, signature, args)
                one = context.get_constant(types.int64, 1)
                return builder.atomic_rmw("add", ptr, one, "seq_cst")

            return types.int64(counter, index), codegen

        _FETCH_ADD.append(fetch_add)
    return _FETCH_ADD[0]


_PREFETCH = []


def _prefetch():
    """`prefetch(array, i)`: asks the CPU to bring the cache line of array[i] (a 1-D array), or of
    the row array[i]'s first item (a 2-D one), in without waiting for it (LLVM's llvm.prefetch, a read kept in every level). No result, no
    effect on what the kernel computes: where a load would miss, issuing it early lets it
    overlap with the loads before it."""
    if not _PREFETCH:
        _numba()
        from llvmlite import ir
        from numba.core import cgutils, types
        from numba.extending import intrinsic

        @intrinsic
        def prefetch(typingctx, array, index):
            # array[index] of a 1-D array, or the row array[index] (its first item) of a 2-D one
            if not (
                isinstance(array, types.Array)
                and array.ndim in (1, 2)
                and isinstance(index, types.Integer)
            ):
                return None

            def codegen(context, builder, signature, args):
                ptr = _row_pointer(context, builder, signature, args)
                i8p = ir.IntType(8).as_pointer()
                i32 = ir.IntType(32)
                fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
                fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
                builder.call(
                    fn,
                    [builder.bitcast(ptr, i8p), i32(0), i32(3), i32(1)],
                )
                return context.get_dummy_value()

            return types.void(array, index), codegen

        _PREFETCH.append(prefetch)
    return _PREFETCH[0]


def __getattr__(name):
    # `from core.jit import prange, fetch_add, prefetch`: numba's parallel loop (numba knows it by
    # that object) and this module's two intrinsics, made when a kernel module first asks, so
    # that importing this module alone loads no numba.
    if name == "prange":
        return _numba().prange
    if name == "fetch_add":
        return _fetch_add()
    if name == "prefetch":
        return _prefetch()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
