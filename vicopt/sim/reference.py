"""The reference motion of a problem's ``trajectory`` section, without the robot.

The depth s_r(t) [m] along the environment direction u, from the surface point, is a
minimum-jerk (quintic, rest-to-rest) interpolation between consecutive waypoints, held outside
them; p_r = p_surface + s_r u. The orientation whose tool z axis is u
(:func:`reference_orientation`) needs one more direction, which :mod:`vicopt.sim.scenario` takes
from the robot's seed pose.

Pure numpy: importing or calling this module loads no robot model, so exports and reports can
use the reference without Pinocchio.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np

from ..problem import Problem
from ..simspec import EnvironmentSpec, TrajectorySpec


def min_jerk(waypoints, t: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position [m], velocity [m/s], acceleration [m/s^2] of a rest-to-rest quintic through
    ``waypoints`` (t [s], s [m]) at times ``t``; constant before the first and after the last."""
    t = np.asarray(t, float)
    s = np.full_like(t, waypoints[-1][1])
    sd = np.zeros_like(t)
    sdd = np.zeros_like(t)
    s[t < waypoints[0][0]] = waypoints[0][1]
    for (t0, s0), (t1, s1) in zip(waypoints[:-1], waypoints[1:], strict=True):
        m = (t >= t0) & (t < t1)
        T = t1 - t0
        tau = (t[m] - t0) / T
        ds = s1 - s0
        s[m] = s0 + ds * (10 * tau**3 - 15 * tau**4 + 6 * tau**5)
        sd[m] = ds / T * (30 * tau**2 - 60 * tau**3 + 30 * tau**4)
        sdd[m] = ds / T**2 * (60 * tau - 180 * tau**2 + 120 * tau**3)
    return s, sd, sdd


def extraction_start(waypoints) -> Optional[float]:
    """Start time [s] of the first segment along which the depth decreases (None if none)."""
    for (t0, s0), (_, s1) in zip(waypoints[:-1], waypoints[1:], strict=True):
        if s1 < s0:
            return float(t0)
    return None


def reference_orientation(u: np.ndarray, x_hint: np.ndarray) -> np.ndarray:
    """Rotation whose z column is u and whose x column is ``x_hint`` (e.g. the seed pose's tool
    x axis) made orthogonal to u (world x or y if x_hint is parallel to u)."""
    z = np.asarray(u, float) / np.linalg.norm(u)
    a = np.asarray(x_hint, float)
    if np.linalg.norm(a - z * (a @ z)) < 1e-6:
        a = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = a - z * (a @ z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def reference_path(problem: Problem) -> Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Depth and reference position, velocity, acceleration on the problem's grid.

    Parameters
    ----------
    problem : Problem
        Its ``environment`` (surface point, direction) and ``trajectory`` (waypoints) sections,
        defaults when absent.

    Returns
    -------
    depth : ndarray, shape (N + 1,)
        s_r(t_n) [m].
    p_ref, v_ref, a_ref : ndarray, shape (N + 1, 3)
        p_r [m], its rate [m/s] and acceleration [m/s^2] in the robot's base frame.
    """
    env = problem.environment or EnvironmentSpec()
    traj = problem.trajectory or TrajectorySpec()
    u = np.asarray(env.direction, float)
    s, sd, sdd = min_jerk(traj.waypoints, problem.times())
    return s, np.asarray(env.surface_point_m, float) + np.outer(s, u), np.outer(sd, u), np.outer(sdd, u)
