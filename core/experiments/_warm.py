"""Imported by the fork server of `esaco bench`'s OMPL pool: every fresh worker forked from it
starts with the planning core and the arm stage imported and the compiled kernels loaded (but no OMPL object, so
each worker can still seed OMPL once)."""

from core import jit, planners
from core.experiments import runner  # noqa: F401

jit.fork_safe()  # the workers are forks of this process, after its warm-up plan (core.jit)
planners.warm_up()
try:  # the arm stage's libraries (pinocchio, python-fcl, toppra), imported once in the server
    import pinocchio  # noqa: F401
    import toppra  # noqa: F401

    from core.arm import collision, energy, pipeline, timing  # noqa: F401
except ImportError:
    pass
