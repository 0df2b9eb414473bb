"""ESACO planning library: scenarios, grid, ACO/EACO/ESACO, smoothing, reference optimum.

SI units inside (metres, radians, seconds); see docs/algorithm.md for how the paper is read.
"""
