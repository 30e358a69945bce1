"""Rigid-body dynamics of a serial chain of revolute joints as CasADi SX expressions.

Built once from a Pinocchio model (joint placements, link inertias), so that the whole
closed-loop step (controller and integration) can be generated as one C function. All
quantities are in the world frame; the base is fixed.

Notation (paper (1)): H(q) qdd + c(q, qd) + g(q) = tau - J(q)^T f_ext. :func:`chain` gives, for
one configuration and velocity, the link poses, the mass matrix H (sum over links of
m J_v^T J_v + J_w^T I J_w) and, by the recursive Newton-Euler algorithm with qdd = 0, the bias
torques h = c + g [N m]. Pinocchio's own ``rnea``/``crba``/``computeFrameJacobian`` are the
reference in ``tests/test_sim_dynamics.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List

import casadi as ca
import numpy as np

#: Entries of constant rotations below this are set to exact zeros (keeps the generated code small).
_ZERO = 1e-12


def _clean(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a[np.abs(a) < _ZERO] = 0.0
    a[np.abs(a - 1.0) < _ZERO] = 1.0
    a[np.abs(a + 1.0) < _ZERO] = -1.0
    return a


@dataclass(frozen=True)
class ChainModel:
    """Constant data of a serial revolute chain, read from a Pinocchio model.

    Attributes
    ----------
    parents : list of int
        Parent joint index (0 = base) of joints 1..n.
    rot, trans : list of ndarray
        Placement of joint i's frame in its parent's frame at q = 0 (3x3, 3) [-, m].
    mass : list of float
        Link masses [kg].
    com : list of ndarray
        COM in the link frame [m].
    inertia : list of ndarray
        Rotational inertia about the COM, link-frame axes (3x3) [kg m^2].
    tool_joint : int
        Joint the tool frame is attached to.
    tool_rot, tool_trans : ndarray
        Tool frame placement in that joint's frame [-, m].
    gravity : ndarray
        Gravity acceleration in the world frame [m/s^2].
    armature : ndarray
        Reflected rotor inertia added to the diagonal of H (Pinocchio's ``model.armature``) [kg m^2].
    """

    parents: List[int]
    rot: List[np.ndarray]
    trans: List[np.ndarray]
    mass: List[float]
    com: List[np.ndarray]
    inertia: List[np.ndarray]
    tool_joint: int
    tool_rot: np.ndarray
    tool_trans: np.ndarray
    gravity: np.ndarray
    armature: np.ndarray

    @property
    def nv(self) -> int:
        return len(self.parents)


def chain_from_pinocchio(model, frame_id: int, tool_offset=(0.0, 0.0, 0.0)) -> ChainModel:
    """Read a :class:`ChainModel` from a Pinocchio ``model``.

    Parameters
    ----------
    model : pinocchio.Model
        Fixed-base model whose joints are all revolute about their local z axis (``JointModelRZ``).
    frame_id : int
        The tool frame (e.g. ``iiwa_link_ee_kuka``).
    tool_offset : sequence of 3 float
        Tool point in the tool frame [m] (e.g. the needle tip).

    Raises
    ------
    ValueError
        A joint that is not a revolute joint about z.
    """
    parents, rot, trans, mass, com, inertia = [], [], [], [], [], []
    for i in range(1, model.njoints):
        if model.joints[i].shortname() != "JointModelRZ":
            raise ValueError(f"joint {model.names[i]!r} is {model.joints[i].shortname()}; only revolute-z "
                             "joints are supported")
        parents.append(int(model.parents[i]))
        rot.append(_clean(model.jointPlacements[i].rotation))
        trans.append(_clean(model.jointPlacements[i].translation))
        mass.append(float(model.inertias[i].mass))
        com.append(np.array(model.inertias[i].lever, dtype=float))
        inertia.append(np.array(model.inertias[i].inertia, dtype=float))
    frame = model.frames[frame_id]
    tool_rot = _clean(frame.placement.rotation)
    tool_trans = _clean(frame.placement.translation) + tool_rot @ np.asarray(tool_offset, float)
    return ChainModel(parents, rot, trans, mass, com, inertia, int(frame.parentJoint), tool_rot,
                      tool_trans, np.array(model.gravity.linear, dtype=float),
                      np.array(model.armature, dtype=float))


def _rz(qi):
    c, s = ca.cos(qi), ca.sin(qi)
    return ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))


@dataclass
class ChainState:
    """Symbolic kinematics and dynamics of one (q, qd) (all world frame).

    Attributes
    ----------
    R, o : list of SX
        Joint frame rotations and origins [m].
    tool_R, tool_p : SX
        Tool frame rotation and tool point position [m].
    J : SX (6, n)
        Tool-point Jacobian, rows (linear; angular), world-aligned: xdot = J qd [m/s, rad/s].
    drift : SX (6,)
        Jdot qd: tool-point classical linear acceleration and angular acceleration at qdd = 0 [m/s^2, rad/s^2].
    tool_v : SX (6,)
        Tool-point velocity (linear; angular).
    H : SX (n, n)
        Joint-space mass matrix [kg m^2].
    h : SX (n,)
        Bias torques c(q, qd) + g(q) [N m].
    """

    R: list
    o: list
    tool_R: object
    tool_p: object
    J: object
    drift: object
    tool_v: object
    H: object
    h: object


def chain(cm: ChainModel, q, qd, gravity=None) -> ChainState:
    """Kinematics, Jacobian, mass matrix and bias torques of a serial chain at (q, qd) (CasADi SX).

    Parameters
    ----------
    cm : ChainModel
        Joint placements, axes and inertias (from the Pinocchio model).
    q : SX, shape (n,)
        Joint positions [rad].
    qd : SX, shape (n,)
        Joint velocities [rad/s].
    gravity : SX or array_like, shape (3,), optional
        Gravity [m/s^2] overriding ``cm.gravity`` (e.g. a symbolic parameter).

    Returns
    -------
    ChainState
        World-frame frames, tool Jacobian and drift, mass matrix H (n, n) [kg m^2] and bias
        torques h (n,) [N m] (Coriolis, centrifugal and gravity, recursive Newton-Euler).
    """
    n = cm.nv
    g = ca.SX(cm.gravity) if gravity is None else gravity
    R = [None] * (n + 1)
    o = [None] * (n + 1)
    w = [None] * (n + 1)      # angular velocity [rad/s]
    al = [None] * (n + 1)     # angular acceleration at qdd = 0 [rad/s^2]
    a = [None] * (n + 1)      # classical acceleration of the joint origin at qdd = 0, gravity included
    R[0], o[0] = ca.SX.eye(3), ca.SX.zeros(3)
    w[0], al[0] = ca.SX.zeros(3), ca.SX.zeros(3)
    a[0] = -g  # base accelerates "up": gravity as a fictitious force (RNEA)
    z = [None] * (n + 1)
    for i in range(1, n + 1):
        p = cm.parents[i - 1]
        R[i] = ca.mtimes(ca.mtimes(R[p], ca.SX(cm.rot[i - 1])), _rz(q[i - 1]))
        r = ca.mtimes(R[p], ca.SX(cm.trans[i - 1]))
        o[i] = o[p] + r
        z[i] = R[i][:, 2]
        w[i] = w[p] + z[i] * qd[i - 1]
        al[i] = al[p] + ca.cross(w[p], z[i] * qd[i - 1])
        a[i] = a[p] + ca.cross(al[p], r) + ca.cross(w[p], ca.cross(w[p], r))
    # chain of ancestors of each joint (joints that move it)
    anc = [[] for _ in range(n + 1)]
    for i in range(1, n + 1):
        p = cm.parents[i - 1]
        anc[i] = anc[p] + [i]
    # RNEA backward pass with qdd = 0 and mass matrix from link Jacobians
    f = [ca.SX.zeros(3) for _ in range(n + 1)]
    nm = [ca.SX.zeros(3) for _ in range(n + 1)]
    H = ca.SX.zeros(n, n)
    for i in range(n, 0, -1):
        rc = ca.mtimes(R[i], ca.SX(cm.com[i - 1]))
        Iw = ca.mtimes(ca.mtimes(R[i], ca.SX(cm.inertia[i - 1])), R[i].T)
        ac = a[i] + ca.cross(al[i], rc) + ca.cross(w[i], ca.cross(w[i], rc))
        F = cm.mass[i - 1] * ac
        N = ca.mtimes(Iw, al[i]) + ca.cross(w[i], ca.mtimes(Iw, w[i]))
        f[i] = f[i] + F
        nm[i] = nm[i] + N + ca.cross(rc, F)
        p = cm.parents[i - 1]
        if p > 0:
            f[p] = f[p] + f[i]
            nm[p] = nm[p] + nm[i] + ca.cross(o[i] - o[p], f[i])
        cols = anc[i]
        c_world = o[i] + rc
        Jv = ca.horzcat(*[ca.cross(z[j], c_world - o[j]) for j in cols])
        Jw = ca.horzcat(*[z[j] for j in cols])
        Hi = cm.mass[i - 1] * ca.mtimes(Jv.T, Jv) + ca.mtimes(ca.mtimes(Jw.T, Iw), Jw)
        idx = [j - 1 for j in cols]
        for aa, ja in enumerate(idx):
            for bb, jb in enumerate(idx):
                H[ja, jb] = H[ja, jb] + Hi[aa, bb]
    for i in range(n):
        if cm.armature[i] != 0.0:
            H[i, i] = H[i, i] + float(cm.armature[i])
    h = ca.vertcat(*[ca.dot(z[i], nm[i]) for i in range(1, n + 1)])
    # tool point
    k = cm.tool_joint
    tool_R = ca.mtimes(R[k], ca.SX(cm.tool_rot))
    rt = ca.mtimes(R[k], ca.SX(cm.tool_trans))
    tool_p = o[k] + rt
    cols = anc[k]
    Jv = ca.SX.zeros(3, n)
    Jw = ca.SX.zeros(3, n)
    for j in cols:
        Jv[:, j - 1] = ca.cross(z[j], tool_p - o[j])
        Jw[:, j - 1] = z[j]
    J = ca.vertcat(Jv, Jw)
    v_lin = ca.mtimes(Jv, qd)
    v_ang = w[k]
    # drift with gravity removed from the base acceleration
    a_tool = a[k] + g + ca.cross(al[k], rt) + ca.cross(w[k], ca.cross(w[k], rt))
    drift = ca.vertcat(a_tool, al[k])
    return ChainState(R=R, o=o, tool_R=tool_R, tool_p=tool_p, J=J, drift=drift,
                      tool_v=ca.vertcat(v_lin, v_ang), H=H, h=h)


def cholesky_factor(H):
    """Lower Cholesky factor of a symmetric positive definite SX matrix, as nested lists
    (unrolled, no pivoting; n <= 7 here). Reuse it with :func:`cholesky_apply`."""
    n = H.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = H[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    return L


def cholesky_apply(L, b):
    """Solve (L L^T) x = b with a factor from :func:`cholesky_factor`; ``b`` may have columns."""
    n = len(L)
    inv = [1.0 / L[i][i] for i in range(n)]
    cols = []
    for c in range(b.shape[1]):
        y = [None] * n
        for i in range(n):
            s = b[i, c]
            for k in range(i):
                s = s - L[i][k] * y[k]
            y[i] = s * inv[i]
        x = [None] * n
        for i in range(n - 1, -1, -1):
            s = y[i]
            for k in range(i + 1, n):
                s = s - L[k][i] * x[k]
            x[i] = s * inv[i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


def cholesky_solve(H, b):
    """Solve H x = b for a symmetric positive definite SX matrix H."""
    return cholesky_apply(cholesky_factor(H), b)
