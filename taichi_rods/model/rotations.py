"""Rotations of directors, the arithmetic written once for numpy and for the kernels.

The functions here are plain arithmetic on their arguments, so the same definition serves a
float, a numpy array, and (wrapped as `ti.func` in solver/kernels.py and solver/lanes.py) a
Taichi scalar or a vector of lanes. The switches say where each series is exact to round-off in
float64; beyond them the kernels evaluate the closed forms (sin, cos, acos), branch by branch in
the per-system kernel and as a per-lane fix-up in the lane kernel.
"""
from __future__ import annotations

import numpy as np

# exp(-[phi]x): the Taylor series of sin(theta)/theta and (1 - cos theta)/theta^2 below this
# theta^2 (|phi| < 1e-2), where their next terms are below 1e-17 relative
ROTATION_SERIES_MAX_THETA2 = 1e-4
# the rotation vector of a rotation: the series of theta / sin(theta) in sin^2(theta) below this
# (an element-to-element turn under about 2.9 degrees) and where the trace is at least 1
LOG_SERIES_MAX_SIN2 = 2.5e-3
LOG_SERIES_MIN_TRACE = 1.0
# added to a length before dividing by it, and the floor of sin(theta) in theta / sin(theta)
TINY = 1e-300
# a state's sum of positions and velocities at or beyond this magnitude is no longer finite
FINITE_LIMIT = 1e300
# an element turning more than this squared angle (rad^2) in one step: the step has gone unstable
SPIN_LIMIT_RAD2 = 1.0


def rotation_series(th2):
    """(sin(theta)/theta, (1 - cos theta)/theta^2) by their Taylor series in theta^2 = th2."""
    return 1.0 - th2 / 6.0 * (1.0 - th2 / 20.0), 0.5 - th2 / 24.0 * (1.0 - th2 / 30.0)


def theta_over_sin_series(s2):
    """theta / sin(theta) by its series in s2 = sin^2(theta)."""
    return 1.0 + s2 * (1.0 / 6.0 + s2 * (3.0 / 40.0 + s2 * (5.0 / 112.0 + s2 * 35.0 / 1152.0)))


def relative_rotation_vector(q_next: np.ndarray, q_prev: np.ndarray) -> np.ndarray:
    """The rotation vector of Q_next Q_prev^T (Ref. 4's curvature times the Voronoi length), as
    the kernels compute it: with M - M^T = 2 sin(theta) [u]x, the vector -theta u."""
    m = q_next @ q_prev.T
    v = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    s2 = 0.25 * float(v @ v)
    tr = float(np.trace(m))
    if s2 > LOG_SERIES_MAX_SIN2 or tr < LOG_SERIES_MIN_TRACE:
        th = float(np.arccos(0.5 * min(max(tr, -1.0), 3.0) - 0.5))
        ratio = th / max(np.sin(th), TINY)
    else:
        ratio = theta_over_sin_series(s2)
    return -0.5 * ratio * v
