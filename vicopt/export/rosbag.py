"""ROS 2 bag of a profile for ICube's ``cartesian_vic_controller`` (written with ``rosbags``).

One ``cartesian_control_msgs/msg/CompliantFrameTrajectory`` per sample t_n, on the topic the
controller subscribes to (default ``/cartesian_vic_controller/reference_compliant_frame_trajectory``),
recorded at t_start + t_n. Each message holds one ``CartesianTrajectoryPoint`` and one
``CartesianCompliance``:

- headers (message, point, compliance): stamp t_start + t_n, ``frame_id`` as given;
- point: the reference pose, velocity and acceleration at t_n (from the problem's trajectory
  when it has one, as ``vicopt simulate`` builds it; else a constant pose, identity by default,
  at rest), zero wrench, and
  ``time_from_start`` = t_n (time since the profile's first sample; ``zero`` on request);
- compliance: inertia, damping and stiffness as 6x6 matrices, 36 doubles row-major, axes
  ordered x, y, z, rx, ry, rz (:data:`vicopt.profile.AXIS_ORDER`), diagonal: the profile's mass
  m [kg], d_n [N s/m], k_n [N/m] on its axes, :data:`DEFAULT_UNNAMED_AXES` (or the caller's
  values) on the axes the problem does not name; layout two dimensions "rows" (6, stride 36)
  and "cols" (6, stride 6).

The bag is built in a temporary directory beside the output and renamed into place, so a
failure leaves nothing behind.
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, Mapping, Optional, Tuple

import numpy as np
from rosbags.rosbag2 import StoragePlugin, Writer

from ..errors import InputError
from ..problem import Problem
from ..profile import AXIS_ORDER, Profile
from .msgs import COMPLIANT_FRAME_TRAJECTORY, DEFAULT_DISTRO, make_typestore

DEFAULT_TOPIC = "/cartesian_vic_controller/reference_compliant_frame_trajectory"
#: Storage plugins (rosbag2 storage identifiers).
BAG_STORAGES: Dict[str, StoragePlugin] = {"sqlite3": StoragePlugin.SQLITE3, "mcap": StoragePlugin.MCAP}
#: rosbag2 metadata versions rosbags can write.
BAG_VERSIONS = (8, 9)


@dataclass(frozen=True)
class AxisDefault:
    """Constant impedance of an axis the problem does not name.

    Attributes
    ----------
    mass : float
        m [kg] (kg m^2 on rotations).
    stiffness : float
        k [N/m] (N m/rad).
    damping : float
        d [N s/m] (N m s/rad).
    """

    mass: float
    stiffness: float
    damping: float


def _zeta_damping(zeta: float, mass: float, stiffness: float) -> float:
    return 2.0 * zeta * math.sqrt(mass * stiffness)


#: Defaults for unnamed axes: the values of cartesian_vic_controller's example impedance
#: configuration (config/example_impedance_controller_config.yaml): inertia 5 kg and stiffness
#: 200 N/m with damping ratio 0.9 on translations; 0.1 kg m^2, 2 N m/rad, ratio 0.99 on
#: rotations; damping d = 2 zeta sqrt(m k). Constant impedance is passive for every storage.
DEFAULT_UNNAMED_AXES: Mapping[str, AxisDefault] = {
    **{a: AxisDefault(5.0, 200.0, _zeta_damping(0.9, 5.0, 200.0)) for a in ("x", "y", "z")},
    **{a: AxisDefault(0.1, 2.0, _zeta_damping(0.99, 0.1, 2.0)) for a in ("rx", "ry", "rz")},
}

#: Identity pose: position (0, 0, 0) [m], quaternion (x, y, z, w) = (0, 0, 0, 1).
IDENTITY_POSE = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)

_TOPIC_RE = re.compile(r"^/?[A-Za-z_~][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def check_topic(topic: str) -> str:
    """A ROS 2 topic name (tokens of letters, digits and underscores, not starting with a digit)."""
    if not _TOPIC_RE.match(topic) or "__" in topic:
        raise InputError("--topic", topic, "not a valid ROS 2 topic name")
    return topic


# ------------------------------------------------------------------ arrays
def compliance_arrays(profile: Profile, unnamed: Optional[Mapping[str, AxisDefault]] = None
                      ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Row-major 6x6 inertia, damping and stiffness at every sample, shape (N + 1, 36) each.

    Diagonal entries 7 i (i = index of the axis in x, y, z, rx, ry, rz): the profile's m, d_n,
    k_n on its axes, the ``unnamed`` defaults (:data:`DEFAULT_UNNAMED_AXES` where not given)
    elsewhere; off-diagonal entries 0.
    """
    defaults = {**DEFAULT_UNNAMED_AXES, **(unnamed or {})}
    n = profile.n_samples
    M, D, K = (np.zeros((n, 36)) for _ in range(3))
    for i, axis in enumerate(AXIS_ORDER):
        j = 7 * i
        if axis in profile.axes:
            ax = profile.axes[axis]
            M[:, j] = ax.mass
            D[:, j] = ax.d
            K[:, j] = ax.k
        else:
            dflt = defaults[axis]
            M[:, j], D[:, j], K[:, j] = dflt.mass, dflt.damping, dflt.stiffness
    return M, D, K


def quaternion_xyzw(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's branch choice)."""
    R = np.asarray(R, dtype=float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    qa = np.array(q)
    qa /= np.linalg.norm(qa)
    return -qa if qa[3] < 0.0 else qa


def reference_motion(problem: Problem, t: np.ndarray, pose: Optional[Tuple[float, ...]] = None
                     ) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reference pose, twist and acceleration at each sample.

    With a ``trajectory`` section: the reference of ``vicopt simulate``
    (:func:`vicopt.sim.reference.reference_path`: ``p_ref``, ``v_ref``, ``a_ref`` along the
    environment direction, and the constant tool orientation of
    :func:`vicopt.sim.scenario.reference_rotation`, in the robot model's base frame; angular
    rates zero). Only that orientation loads the robot model (one forward-kinematics call).
    Without one: the constant ``pose`` (identity by default), zero twist and acceleration.

    Parameters
    ----------
    problem : Problem
        Its ``trajectory`` section, if any, defines the motion.
    t : ndarray, shape (N + 1,)
        Sample times [s].
    pose : tuple of 7 float, optional
        Constant pose (x, y, z [m], quaternion x, y, z, w) when the problem has no trajectory.

    Returns
    -------
    poses : ndarray, shape (N + 1, 7)
        Position x, y, z [m], quaternion x, y, z, w.
    twists, accels : ndarray, shape (N + 1, 6)
        Linear [m/s, m/s^2] then angular [rad/s, rad/s^2] parts.

    Raises
    ------
    InputError
        ``pose`` is given for a problem with a trajectory section.
    """
    n = len(t)
    traj = getattr(problem, "trajectory", None)
    if traj is not None:
        if pose is not None:
            raise InputError("--pose", pose, "the problem has a trajectory section; a constant pose would override it")
        from ..sim.reference import reference_path
        from ..sim.scenario import reference_rotation

        _, p_ref, v_ref, a_ref = reference_path(problem)
        R_ref = reference_rotation(problem)
        if p_ref.shape != (n, 3) or v_ref.shape != (n, 3) or a_ref.shape != (n, 3):
            raise InputError("trajectory", p_ref.shape, f"reference must have {n} samples")
        poses = np.column_stack([p_ref, np.tile(quaternion_xyzw(R_ref), (n, 1))])
        zeros = np.zeros((n, 3))
        motion = (poses, np.column_stack([v_ref, zeros]), np.column_stack([a_ref, zeros]))
        if not all(np.all(np.isfinite(x)) for x in motion):
            raise InputError("trajectory", "reference", "is not finite")
        return motion
    p = np.asarray(IDENTITY_POSE if pose is None else pose, dtype=float)
    if p.shape != (7,) or not np.all(np.isfinite(p)):
        raise InputError("--pose", pose, "needs 7 finite numbers: x y z qx qy qz qw")
    qn = float(np.linalg.norm(p[3:]))
    if abs(qn - 1.0) > 1e-9:
        raise InputError("--pose", pose, f"quaternion must have unit norm (norm {qn:.12g})")
    return np.tile(p, (n, 1)), np.zeros((n, 6)), np.zeros((n, 6))


def stamps_ns(t: np.ndarray, start_ns: int = 0) -> np.ndarray:
    """Integer nanosecond stamps start_ns + round(t_n 1e9), shape (N + 1,)."""
    return int(start_ns) + np.rint(np.asarray(t) * 1e9).astype(np.int64)


# ------------------------------------------------------------------ messages
class _Builder:
    """Message objects of one typestore, built field by field."""

    def __init__(self, store):
        T = store.types
        self.store = store
        self.Time = T["builtin_interfaces/msg/Time"]
        self.Duration = T["builtin_interfaces/msg/Duration"]
        self.Header = T["std_msgs/msg/Header"]
        self.Pose = T["geometry_msgs/msg/Pose"]
        self.Point = T["geometry_msgs/msg/Point"]
        self.Quaternion = T["geometry_msgs/msg/Quaternion"]
        self.Vector3 = T["geometry_msgs/msg/Vector3"]
        self.Twist = T["geometry_msgs/msg/Twist"]
        self.Accel = T["geometry_msgs/msg/Accel"]
        self.Wrench = T["geometry_msgs/msg/Wrench"]
        self.F64 = T["std_msgs/msg/Float64MultiArray"]
        self.Layout = T["std_msgs/msg/MultiArrayLayout"]
        self.Dim = T["std_msgs/msg/MultiArrayDimension"]
        self.Point_ = T["cartesian_control_msgs/msg/CartesianTrajectoryPoint"]
        self.Compliance = T["cartesian_control_msgs/msg/CartesianCompliance"]
        self.Frame = T[COMPLIANT_FRAME_TRAJECTORY]
        self.layout = self.Layout(dim=[self.Dim(label="rows", size=6, stride=36),
                                       self.Dim(label="cols", size=6, stride=6)], data_offset=0)
        zero = self.Vector3(x=0.0, y=0.0, z=0.0)
        self.wrench = self.Wrench(force=zero, torque=zero)

    def _vec(self, v) -> object:
        return self.Vector3(x=v[0], y=v[1], z=v[2])

    def message(self, stamp_ns: int, frame_id: str, pose: np.ndarray, twist: np.ndarray, accel: np.ndarray,
                from_start_ns: int, inertia: np.ndarray, damping: np.ndarray, stiffness: np.ndarray):
        sec, nsec = divmod(int(stamp_ns), 1_000_000_000)
        fsec, fnsec = divmod(int(from_start_ns), 1_000_000_000)
        header = self.Header(stamp=self.Time(sec=sec, nanosec=nsec), frame_id=frame_id)
        p, tw, ac = pose.tolist(), twist.tolist(), accel.tolist()
        point = self.Point_(
            header=header,
            pose=self.Pose(position=self.Point(x=p[0], y=p[1], z=p[2]),
                           orientation=self.Quaternion(x=p[3], y=p[4], z=p[5], w=p[6])),
            velocity=self.Twist(linear=self._vec(tw[:3]), angular=self._vec(tw[3:])),
            acceleration=self.Accel(linear=self._vec(ac[:3]), angular=self._vec(ac[3:])),
            wrench=self.wrench,
            time_from_start=self.Duration(sec=fsec, nanosec=fnsec))
        comp = self.Compliance(header=header,
                               inertia=self.F64(layout=self.layout, data=inertia),
                               damping=self.F64(layout=self.layout, data=damping),
                               stiffness=self.F64(layout=self.layout, data=stiffness))
        return self.Frame(header=header, cartesian_trajectory_points=[point], compliance_at_points=[comp])


def write_bag(out: str | Path, profile: Profile, problem: Problem, *, topic: str = DEFAULT_TOPIC,
              frame_id: str = "", distro: str = DEFAULT_DISTRO, storage: str = "sqlite3", version: int = 9,
              start_ns: int = 0, pose: Optional[Tuple[float, ...]] = None,
              unnamed: Optional[Mapping[str, AxisDefault]] = None, time_from_start: str = "profile",
              custom_data: Optional[Mapping[str, str]] = None) -> int:
    """Write the rosbag2 directory ``out``; return the number of messages.

    Parameters
    ----------
    out : path
        Bag directory to create (must not exist).
    profile, problem : Profile, Problem
        The profile (already checked against the problem) and its problem.
    topic : str
        Topic of the messages.
    frame_id : str
        ``frame_id`` of every header (the frame of the reference pose).
    distro : {"humble", "iron", "jazzy"}
        ROS 2 distribution of the std_msgs / geometry_msgs definitions stored in the bag.
    storage : {"sqlite3", "mcap"}
        rosbag2 storage plugin.
    version : {8, 9}
        rosbag2 metadata version.
    start_ns : int
        Stamp of the first sample [ns since the epoch]; sample n is at start_ns + t_n.
    pose : tuple of 7 floats, optional
        Constant reference pose (x, y, z [m], qx, qy, qz, qw) when the problem has no trajectory.
    unnamed : mapping, optional
        Impedance of axes the problem does not name (default :data:`DEFAULT_UNNAMED_AXES`).
    time_from_start : {"profile", "zero"}
        ``time_from_start`` of the point: t_n, or 0 (the point applies at the header stamp).
    custom_data : mapping, optional
        Key/value strings stored in the bag's metadata (provenance).
    """
    check_topic(topic)
    if storage not in BAG_STORAGES:
        raise InputError("--bag-storage", storage, f"must be one of {', '.join(BAG_STORAGES)}")
    if version not in BAG_VERSIONS:
        raise InputError("--bag-version", version, f"must be one of {BAG_VERSIONS}")
    if time_from_start not in ("profile", "zero"):
        raise InputError("--time-from-start", time_from_start, "must be 'profile' or 'zero'")
    if start_ns < 0:
        raise InputError("--start-time", start_ns, "must be >= 0")
    dest = Path(out)
    if dest.exists():
        raise InputError("-o", str(dest), "already exists (a bag is a new directory; remove it or choose another name)")
    store = make_typestore(distro)
    poses, twists, accels = reference_motion(problem, profile.t, pose)
    M, D, K = compliance_arrays(profile, unnamed)
    stamps = stamps_ns(profile.t, start_ns)
    rel = stamps_ns(profile.t) if time_from_start == "profile" else np.zeros(len(stamps), dtype=np.int64)
    build = _Builder(store)
    serialize = store.serialize_cdr

    from ..atomic import OutputSet

    with OutputSet() as staged:
        tmp = staged.scratch(dest)
        bag = tmp / dest.name
        import sqlite3

        from rosbags.rosbag2 import WriterError

        try:
            writer = Writer(bag, version=version, storage_plugin=BAG_STORAGES[storage])
            writer.open()
            try:
                for key, value in (custom_data or {}).items():
                    writer.set_custom_data(key, value)
                conn = writer.add_connection(topic, COMPLIANT_FRAME_TRAJECTORY, typestore=store)
                for n in range(len(stamps)):
                    msg = build.message(int(stamps[n]), frame_id, poses[n], twists[n], accels[n], int(rel[n]),
                                        M[n], D[n], K[n])
                    writer.write(conn, int(stamps[n]), serialize(msg, COMPLIANT_FRAME_TRAJECTORY))
            finally:
                writer.close()
        except (sqlite3.Error, WriterError) as exc:  # a full disk surfaces here, not as OSError
            raise InputError("-o", str(dest), f"cannot be written ({str(exc).splitlines()[0]})") from None
        os.rename(bag, dest)
    return len(stamps)
