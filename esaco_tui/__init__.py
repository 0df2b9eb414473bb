"""The faces of the product: the `esaco` CLI and the Textual app.

Imported first by every one of them (`esaco`, `esaco-tui`, the warm server), so this is where the
processes' one setting that must come before numpy lives: OpenBLAS on one thread. The planner's
parallel work runs on numba's threads, and what the product asks of BLAS is tiny (3-vectors,
small Jacobians and Newton steps). OpenBLAS, numpy's copy and scipy's, starts a worker per
further core when it loads, and each spins about 0.1 s before it sleeps: on a 2-core machine
0.18-0.25 s of CPU of a 1.3 s `esaco plan`, whose two processes plan and load the arm stage on
both cores then (its wall time on an idle machine did not change; docs/benchmarks.md). A value
set in the environment wins.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
