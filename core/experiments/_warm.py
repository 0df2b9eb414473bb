"""Imported by the fork server of `esaco bench`'s OMPL pool: every fresh worker forked from it
starts with the planning core imported and its compiled kernels loaded (but no OMPL object, so
each worker can still seed OMPL once)."""

from core import planners
from core.experiments import runner  # noqa: F401

planners.warm_up()
