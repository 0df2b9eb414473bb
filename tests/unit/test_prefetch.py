"""`core.jit.prefetch`, the colony's hint to the CPU (LLVM's llvm.prefetch): it compiles for the
arrays the kernels pass it (1-D, and the rows of a 2-D one), changes no value, and a call it was
not written for is refused when the kernel is typed, not run with a wrong address."""

from __future__ import annotations

import numpy as np
import pytest

numba = pytest.importorskip("numba")

from core import jit  # noqa: E402


def _kernels():
    prefetch = jit._prefetch()

    @numba.njit
    def sums(a, b):
        # every item of a and every row of b asked for ahead, then read
        s = 0.0
        for i in range(a.shape[0]):
            if i + 1 < a.shape[0]:
                prefetch(a, i + 1)
            s += a[i]
        t = 0.0
        for i in range(b.shape[0]):
            if i + 1 < b.shape[0]:
                prefetch(b, i + 1)
            for j in range(b.shape[1]):
                t += b[i, j]
        return s, t

    @numba.njit
    def on_a_cube(c):
        prefetch(c, 0)
        return c[0, 0, 0]

    return sums, on_a_cube


def test_prefetch_changes_no_value_of_a_1d_array_or_a_2d_array_s_rows():
    sums, _ = _kernels()
    rng = np.random.default_rng(7)
    a = rng.random(10_000)
    b = rng.random((3_000, 26))
    a0, b0 = a.copy(), b.copy()
    b.setflags(write=False)  # the colony's heuristic table is read-only
    s, t = sums(a, b)
    assert s == pytest.approx(a0.sum(), rel=1e-12)
    assert t == pytest.approx(b0.sum(), rel=1e-12)
    assert np.array_equal(a, a0) and np.array_equal(b, b0)


def test_prefetch_of_an_array_it_was_not_written_for_is_refused_when_typed():
    _, on_a_cube = _kernels()
    with pytest.raises(numba.core.errors.TypingError):
        on_a_cube(np.zeros((2, 2, 2)))
