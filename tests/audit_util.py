"""Logs for the audit tests: an analytic impedance trajectory, written as CSV or as a rosbag2 of
VicControllerState built message by message with rosbags' own types and serializer (independent
of vicopt's bulk encoder)."""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Iterable, Optional, Sequence

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from vicopt.export.msgs import VIC_CONTROLLER_STATE, make_typestore
from vicopt.profile import AXIS_ORDER

START_NS = 1_650_000_000 * 1_000_000_000


def analytic(n: int = 2001, dt: float = 0.002, axes: Sequence[str] = ("x", "y", "z"), k_step=None, seed: int = 0,
             times: Optional[np.ndarray] = None):
    """An exact impedance trajectory per axis: e(t) smooth, f = m edd + d edot + k e (paper (2)).

    Returns a dict with t (n,), and per quantity an (n, A) array; ``k_step`` = (t_s, factor)
    multiplies k by factor from t_s on (f then uses the new k: the impedance changed level).
    Also ``diss_v1``: the exact int d edot^2 dt per axis (the V1 balance of constant k, d), by a
    fine quadrature of the analytic expressions.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt if times is None else np.asarray(times, float)
    n = len(t)
    A = len(axes)
    amp = rng.uniform(0.002, 0.01, A)
    w1 = rng.uniform(2.0, 6.0, A)
    w2 = rng.uniform(7.0, 15.0, A)
    ph = rng.uniform(0, np.pi, A)
    m = rng.uniform(1.0, 5.0, A)
    k = rng.uniform(200.0, 2000.0, A)
    d = 2 * rng.uniform(0.2, 1.0, A) * np.sqrt(k * m)

    def motion(tt):
        tt = tt[:, None]
        e = amp * (np.sin(w1 * tt + ph) + 0.3 * np.sin(w2 * tt))
        ed = amp * (w1 * np.cos(w1 * tt + ph) + 0.3 * w2 * np.cos(w2 * tt))
        edd = amp * (-w1**2 * np.sin(w1 * tt + ph) - 0.3 * w2**2 * np.sin(w2 * tt))
        return e, ed, edd

    e, ed, edd = motion(t)
    kk = np.tile(k, (n, 1))
    if k_step is not None:
        ts, fac = k_step
        kk[t >= ts] *= fac
    dd = np.tile(d, (n, 1))
    mm = np.tile(m, (n, 1))
    f = mm * edd + dd * ed + kk * e
    fine = np.linspace(0, t[-1], 200_001)
    _, edf, _ = motion(fine)
    diss = np.trapezoid(d * edf**2, fine, axis=0) if hasattr(np, "trapezoid") else np.trapz(d * edf**2, fine, axis=0)
    return {"t": t, "e": e, "edot": ed, "f": f, "k": kk, "d": dd, "m": mm, "axes": tuple(axes), "diss_v1": diss}


def write_csv(path: Path, log: Dict[str, np.ndarray], rows: Optional[Iterable[int]] = None, cell=None) -> Path:
    """CSV of the log (repr floats); ``cell(i, name, value) -> str`` may rewrite cells."""
    axes = log["axes"]
    names = ["t"] + [f"{q}_{a}" for a in axes for q in ("e", "edot", "f", "k", "d", "m")]
    lines = [",".join(names)]
    idx = range(len(log["t"])) if rows is None else rows
    for i in idx:
        vals = [float(log["t"][i])]
        for j, _ in enumerate(axes):
            vals += [float(log[q][i, j]) for q in ("e", "edot", "f", "k", "d", "m")]
        cells = [repr(v) for v in vals]
        if cell is not None:
            cells = [cell(i, nm, c) for nm, c in zip(names, cells, strict=True)]
        lines.append(",".join(cells))
    path.write_text("\n".join(lines) + "\n")
    return path


def rz(theta: np.ndarray) -> np.ndarray:
    """Quaternions (x, y, z, w) of rotations by theta about z."""
    return np.column_stack([np.zeros_like(theta), np.zeros_like(theta), np.sin(theta / 2), np.cos(theta / 2)])


class MessageFactory:
    """VicControllerState objects of rosbags' typestore, from per-sample values."""

    def __init__(self, store=None):
        self.store = store or make_typestore()
        T = self.store.types
        self.T = T
        self.V3 = T["geometry_msgs/msg/Vector3"]

    def f64(self, vals, labels=("rows", "cols")):
        T = self.T
        dims = [T["std_msgs/msg/MultiArrayDimension"](label=lab, size=6, stride=36 if i == 0 else 6)
                for i, lab in enumerate(labels)] if len(vals) else []
        return T["std_msgs/msg/Float64MultiArray"](layout=T["std_msgs/msg/MultiArrayLayout"](dim=dims, data_offset=0),
                                                   data=np.asarray(vals, dtype=float))

    def vec(self, a):
        return self.V3(x=float(a[0]), y=float(a[1]), z=float(a[2]))

    def twist(self, a):
        return self.T["geometry_msgs/msg/Twist"](linear=self.vec(a[:3]), angular=self.vec(a[3:]))

    def accel(self, a):
        return self.T["geometry_msgs/msg/Accel"](linear=self.vec(a[:3]), angular=self.vec(a[3:]))

    def pose(self, a):
        T = self.T
        pt = T["geometry_msgs/msg/Point"](x=float(a[0]), y=float(a[1]), z=float(a[2]))
        return T["geometry_msgs/msg/Pose"](position=pt,
                                          orientation=T["geometry_msgs/msg/Quaternion"](x=float(a[3]), y=float(a[4]),
                                                                                       z=float(a[5]), w=float(a[6])))

    def header(self, ns, frame="base"):
        T = self.T
        stamp = T["builtin_interfaces/msg/Time"](sec=int(ns // 10**9), nanosec=int(ns % 10**9))
        return T["std_msgs/msg/Header"](stamp=stamp,
                                        frame_id=frame)

    def state(self, ns, dpose, dtw, pose, tw, wrench, Mdes, Ddes, Kdes, Mr=(), Dr=(), Kr=(), frame="base",
              joints=7, keys=("tank",)):
        T = self.T
        z6 = np.zeros(6)
        return T[VIC_CONTROLLER_STATE](
            header=self.header(ns, frame), control_mode=T["std_msgs/msg/String"](data="impedance"),
            desired_pose=self.pose(dpose), desired_velocity=self.twist(dtw), desired_acceleration=self.accel(z6),
            desired_inertia=self.f64(Mdes), desired_damping=self.f64(Ddes), desired_stiffness=self.f64(Kdes),
            pose=self.pose(pose), velocity=self.twist(tw), acceleration=self.accel(z6),
            wrench=T["geometry_msgs/msg/Wrench"](force=self.vec(wrench[:3]), torque=self.vec(wrench[3:])),
            rendered_inertia=self.f64(Mr), rendered_damping=self.f64(Dr), rendered_stiffness=self.f64(Kr),
            robot_command_twist=self.twist(z6), joint_command_position=np.arange(joints, dtype=float),
            joint_command_velocity=np.zeros(0), joint_command_acceleration=np.zeros(0),
            joint_command_effort=np.ones(joints),
            natural_inertia=self.f64(np.eye(6).ravel()),
            diagnostic_data=T["cartesian_control_msgs/msg/KeyValues"](header=self.header(ns, ""), keys=list(keys),
                                                                      values=np.ones(len(keys))))


def log_messages(fac: MessageFactory, log, rendered: bool = True, dt_ns: Optional[np.ndarray] = None,
                 rot_axis_theta: bool = True):
    """(stamp_ns, message) of each sample of an :func:`analytic` log on axes among x, y, z, rz.

    Actual pose: a slow drift p(t) (so desired = p + e is not trivially e); rz: actual
    orientation Rz(phi(t)), desired Rz(phi + e_rz). Wrench = -f (external wrench on the robot).
    Axes not in the log get constant diagonal impedance and zero error.
    """
    axes = log["axes"]
    t = log["t"]
    n = len(t)
    stamps = START_NS + (np.rint(t * 1e9).astype(np.int64) if dt_ns is None else dt_ns)
    out = []
    for i in range(n):
        p = np.array([0.5 + 0.01 * t[i], -0.2, 0.3 + 0.002 * np.sin(t[i])])
        v = np.array([0.01, 0.0, 0.002 * np.cos(t[i])])
        phi = 0.3 * t[i]
        e6, ed6, f6 = np.zeros(6), np.zeros(6), np.zeros(6)
        M, D, K = np.eye(6) * 3.0, np.eye(6) * 40.0, np.eye(6) * 300.0
        for j, a in enumerate(axes):
            ai = AXIS_ORDER.index(a)
            e6[ai], ed6[ai], f6[ai] = log["e"][i, j], log["edot"][i, j], log["f"][i, j]
            M[ai, ai], D[ai, ai], K[ai, ai] = log["m"][i, j], log["d"][i, j], log["k"][i, j]
        pose = np.concatenate([p, rz(np.array([phi]))[0]])
        dpose = np.concatenate([p + e6[:3], rz(np.array([phi + e6[5]]))[0]])
        tw = np.concatenate([v, [0.0, 0.0, 0.3]])
        dtw = np.concatenate([v + ed6[:3], [0.0, 0.0, 0.3 + ed6[5]]])
        wrench = -f6
        if rendered:
            # desired matrices deliberately different: the audit must take the rendered ones
            msg = fac.state(stamps[i], dpose, dtw, pose, tw, wrench, (2 * M).ravel(), (2 * D).ravel(), (2 * K).ravel(),
                            M.ravel(), D.ravel(), K.ravel())
        else:
            msg = fac.state(stamps[i], dpose, dtw, pose, tw, wrench, M.ravel(), D.ravel(), K.ravel())
        out.append((int(stamps[i]), msg))
    return out


def write_bag(path: Path, items, topic="/cartesian_vic_controller/status", storage="sqlite3", store=None,
              extra_topics=(), raw_override=None):
    """A rosbag2 of (stamp_ns, message) items, serialised by rosbags one by one.

    ``extra_topics``: (topic, msgtype, [(ns, msg)]) written too. ``raw_override(i, raw) -> raw``
    may alter serialised messages (corruption tests).
    """
    store = store or make_typestore()
    plugin = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}[storage]
    w = Writer(path, version=9, storage_plugin=plugin)
    w.open()
    try:
        conn = w.add_connection(topic, VIC_CONTROLLER_STATE, typestore=store)
        others = [(w.add_connection(tp, mt, typestore=store), msgs, mt) for tp, mt, msgs in extra_topics]
        for i, (ns, msg) in enumerate(items):
            raw = store.serialize_cdr(msg, VIC_CONTROLLER_STATE)
            if raw_override is not None:
                raw = raw_override(i, raw)
            w.write(conn, ns, raw)
        for c, msgs, mt in others:
            for ns, msg in msgs:
                w.write(c, ns, store.serialize_cdr(msg, mt))
    finally:
        w.close()
    return path
