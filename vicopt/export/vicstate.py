"""rosbag2 of ``cartesian_control_msgs/msg/VicControllerState``: the log cartesian_vic_controller
publishes on ``~/status`` once per control cycle, written from arrays (e.g. a simulated run).

:func:`write_state_bag` takes one row per cycle: stamp [ns], desired pose/twist/acceleration,
desired M, D, K (36 doubles row-major), actual pose/twist/acceleration, the measured external
wrench on the robot, rendered M, D, K (or none: the optional fields are left empty). Messages
are serialised in bulk (:class:`vicopt.export.cdr.TemplateEncoder`: one message serialised by
rosbags, the numeric fields overwritten per row; the tests compare its bytes with rosbags'
serializer), so a 300,000-message bag takes seconds. The bag is built in a temporary directory
beside the output and renamed into place.

:func:`sim_state_rows` turns a :class:`vicopt.sim.run.SimResult` into those rows (docs/audit.md,
"simulate --bag").
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Dict, Iterable, Mapping, Optional, Tuple

import numpy as np

from ..errors import InputError
from .msgs import DEFAULT_DISTRO, VIC_CONTROLLER_STATE, make_typestore
from .rosbag import BAG_STORAGES, check_topic

DEFAULT_STATE_TOPIC = "/cartesian_vic_controller/status"
#: Stamp of the first sample of a simulated run [ns since the epoch] (2023-11-14T22:13:20Z):
#: a real clock value, never 0 (a zero header stamp means "not stamped" to the audit).
DEFAULT_START_NS = 1_700_000_000 * 1_000_000_000
#: Messages serialised and written per batch.
BATCH = 8192

#: Row arrays of :func:`write_state_bag` and their widths.
ROW_FIELDS = {"desired_pose": 7, "desired_velocity": 6, "desired_acceleration": 6, "desired_inertia": 36,
              "desired_damping": 36, "desired_stiffness": 36, "pose": 7, "velocity": 6, "acceleration": 6,
              "wrench": 6}
RENDERED = ("rendered_inertia", "rendered_damping", "rendered_stiffness")


def _template(store, rendered: bool, frame_id: str, control_mode: str):
    T = store.types
    V3 = T["geometry_msgs/msg/Vector3"]
    zero3 = V3(x=0.0, y=0.0, z=0.0)
    Dim = T["std_msgs/msg/MultiArrayDimension"]
    layout = T["std_msgs/msg/MultiArrayLayout"](dim=[Dim(label="rows", size=6, stride=36),
                                                     Dim(label="cols", size=6, stride=6)], data_offset=0)
    empty_layout = T["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0)
    F64 = T["std_msgs/msg/Float64MultiArray"]

    def mat(full: bool):
        return F64(layout=layout, data=np.zeros(36)) if full else F64(layout=empty_layout, data=np.zeros(0))

    def pose():
        return T["geometry_msgs/msg/Pose"](position=T["geometry_msgs/msg/Point"](x=0.0, y=0.0, z=0.0),
                                          orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0))

    def twist():
        return T["geometry_msgs/msg/Twist"](linear=zero3, angular=zero3)

    def accel():
        return T["geometry_msgs/msg/Accel"](linear=zero3, angular=zero3)

    Header = T["std_msgs/msg/Header"]
    Time = T["builtin_interfaces/msg/Time"]
    return T[VIC_CONTROLLER_STATE](
        header=Header(stamp=Time(sec=1, nanosec=0), frame_id=frame_id),
        control_mode=T["std_msgs/msg/String"](data=control_mode),
        desired_pose=pose(), desired_velocity=twist(), desired_acceleration=accel(),
        desired_inertia=mat(True), desired_damping=mat(True), desired_stiffness=mat(True),
        pose=pose(), velocity=twist(), acceleration=accel(),
        wrench=T["geometry_msgs/msg/Wrench"](force=zero3, torque=zero3),
        rendered_inertia=mat(rendered), rendered_damping=mat(rendered), rendered_stiffness=mat(rendered),
        robot_command_twist=twist(), joint_command_position=np.zeros(0), joint_command_velocity=np.zeros(0),
        joint_command_acceleration=np.zeros(0), joint_command_effort=np.zeros(0),
        natural_inertia=mat(False),
        diagnostic_data=T["cartesian_control_msgs/msg/KeyValues"](header=Header(stamp=Time(sec=0, nanosec=0),
                                                                               frame_id=""),
                                                                  keys=[], values=np.zeros(0)))


def state_encoder(store, rendered: bool, frame_id: str = "", control_mode: str = "impedance"):
    """The :class:`~vicopt.export.cdr.TemplateEncoder` of the messages :func:`write_state_bag` writes.

    Parameters
    ----------
    store : rosbags Typestore
        Typestore with the ``cartesian_control_msgs`` definitions.
    rendered : bool
        Whether the rendered inertia, damping and stiffness fields are written per message.
    frame_id : str, optional
        ``header.frame_id`` of every message.
    control_mode : str, optional
        The message's control mode string.

    Returns
    -------
    TemplateEncoder
    """
    from .cdr import TemplateEncoder

    wanted = {"header.stamp.sec": 0, "header.stamp.nanosec": 0}
    for name, w in ROW_FIELDS.items():
        wanted[name + ".data" if w == 36 else name] = 0
    if rendered:
        for name in RENDERED:
            wanted[name + ".data"] = 0
    return TemplateEncoder(store, VIC_CONTROLLER_STATE, _template(store, rendered, frame_id, control_mode), wanted)


def _columns(stamps: np.ndarray, rows: Mapping[str, np.ndarray], rendered_expected: Optional[bool] = None):
    """Validated encoder columns of one batch; returns (columns, has_rendered)."""
    n = len(stamps)
    if n == 0 or np.any(stamps <= 0):
        raise InputError("stamps", n, "need at least one stamp, all > 0 ns")
    rendered = [k for k in RENDERED if k in rows]
    if rendered and len(rendered) != 3:
        raise InputError("rows", ",".join(rendered), "give all three rendered matrices or none")
    if rendered_expected is not None and bool(rendered) != rendered_expected:
        raise InputError("rows", ",".join(rendered) or "no rendered matrices", "differs from the first batch")
    cols: Dict[str, np.ndarray] = {}
    for name, w in list(ROW_FIELDS.items()) + [(k, 36) for k in rendered]:
        if name not in rows:
            raise InputError("rows", name, "missing")
        a = np.asarray(rows[name], dtype=float)
        if a.shape != (n, w):
            raise InputError(f"rows.{name}", a.shape, f"must have shape ({n}, {w})")
        cols[name + ".data" if w == 36 else name] = a
    cols["header.stamp.sec"], cols["header.stamp.nanosec"] = stamps // 1_000_000_000, stamps % 1_000_000_000
    return cols, bool(rendered)


def write_state_bag(out: str | Path, stamps_ns: np.ndarray, rows: Mapping[str, np.ndarray], **kw) -> int:
    """Write a rosbag2 directory ``out`` of VicControllerState messages; return their number.

    Parameters
    ----------
    stamps_ns : ndarray of int (n,)
        Header stamps (also the bag's receive times) [ns since the epoch], > 0.
    rows : mapping
        Every key of :data:`ROW_FIELDS` as an (n, width) array, and optionally the three
        :data:`RENDERED` keys (n, 36) (all three or none; without them those fields are empty).
    **kw
        As :func:`write_state_batches`.
    """
    stamps = np.asarray(stamps_ns, dtype=np.int64)

    def batches():
        for a in range(0, max(len(stamps), 1), BATCH):
            yield stamps[a:a + BATCH], {k: np.asarray(v)[a:a + BATCH] for k, v in rows.items()}
    return write_state_batches(out, batches(), **kw)


def write_state_batches(out: str | Path, batches: Iterable[Tuple[np.ndarray, Mapping[str, np.ndarray]]], *,
                        topic: str = DEFAULT_STATE_TOPIC, frame_id: str = "", control_mode: str = "impedance",
                        storage: str = "sqlite3", distro: str = DEFAULT_DISTRO,
                        custom_data: Optional[Mapping[str, str]] = None) -> int:
    """:func:`write_state_bag` from batches of (stamps, rows), so a long log is never held whole (the benchmark's
    300,000-message bag).

    Parameters
    ----------
    out : str or Path
        The rosbag2 directory to create (must not exist); staged and renamed into place.
    batches : iterable of (ndarray, mapping)
        (stamps [ns since the epoch], rows) as :func:`write_state_bag` takes them; stamps must
        increase across batches.
    topic : str, optional
        Topic of the messages.
    frame_id : str, optional
        ``header.frame_id`` of every message.
    control_mode : str, optional
        The message's control mode string.
    storage : {"sqlite3", "mcap"}, optional
        The bag's storage plugin.
    distro : str, optional
        ROS 2 distribution whose message definitions are stored.
    custom_data : mapping of str to str, optional
        Key-value pairs written into the bag's metadata.

    Returns
    -------
    int
        Number of messages written.

    Raises
    ------
    InputError
        Bad topic or storage, ``out`` exists, or a batch whose stamps or rows are malformed.
    """
    check_topic(topic)
    if storage not in BAG_STORAGES:
        raise InputError("--bag-storage", storage, f"must be one of {', '.join(BAG_STORAGES)}")
    dest = Path(out)
    if dest.exists():
        raise InputError("bag", str(dest), "already exists")
    from rosbags.rosbag2 import Writer

    store = make_typestore(distro)
    encoders: Dict[bool, object] = {}
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    total = 0
    try:
        bag = tmp / dest.name
        writer = Writer(bag, version=9, storage_plugin=BAG_STORAGES[storage])
        writer.open()
        try:
            for key, value in (custom_data or {}).items():
                writer.set_custom_data(key, value)
            conn = writer.add_connection(topic, VIC_CONTROLLER_STATE, typestore=store)
            write = writer.write
            has_rendered: Optional[bool] = None
            for stamps, rows in batches:
                stamps = np.asarray(stamps, dtype=np.int64)
                cols, has_rendered = _columns(stamps, rows, has_rendered)
                if has_rendered not in encoders:
                    encoders[has_rendered] = state_encoder(store, has_rendered, frame_id, control_mode)
                msgs = encoders[has_rendered].encode(cols)
                for i, ts in enumerate(stamps.tolist()):
                    write(conn, ts, msgs[i].tobytes())
                total += len(stamps)
        finally:
            writer.close()
        if total == 0:
            raise InputError("stamps", 0, "need at least one message")
        os.rename(bag, dest)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return total


# ---------------------------------------------------------------------- simulated runs
def _diag36(cols: np.ndarray) -> np.ndarray:
    """(n, 6) diagonals -> (n, 36) row-major matrices."""
    out = np.zeros((len(cols), 36))
    out[:, 7 * np.arange(6)] = cols
    return out


def sim_state_rows(res, scenario) -> Dict[str, np.ndarray]:
    """The VicControllerState rows of a simulated run, as the controller would publish them.

    Sample n (t_n, the 500 Hz grid): desired pose = (p_ref(t_n), R_ref), desired twist (v_ref, 0),
    desired acceleration (a_ref, 0); actual pose = tool point position and orientation at q(t_n)
    (Pinocchio forward kinematics), actual twist = tool velocity (J(q) qd, world-aligned),
    actual acceleration not simulated (zeros); wrench = the external wrench on the robot,
    i.e. minus the simulated wrench of the robot on the environment; rendered K, D, M = the
    impedance applied over [t_n, t_n+1) (translation k_n, d_n, m; rotation the constant
    orientation impedance of the controller), diagonal; desired K, D = the desired level the
    run was given (``k_des`` of depth-triggered and tank runs, with d = 2 zeta sqrt(k m); the
    problem's desired profile for time-scheduled runs).
    """
    import pinocchio as pin

    from ..sim.robot import PARAM, STATE
    from .rosbag import quaternion_xyzw

    n = len(res.t)
    rob = scenario.robot
    P = scenario.params
    ko, do, mo = (float(P[PARAM.index(k)]) for k in ("ko", "do", "mo"))
    q_all = res.X[:n, STATE["q"]]
    v_all = res.X[:n, STATE["v"]]
    quat = np.zeros((n, 4))
    omega = np.zeros((n, 3))
    for i in range(n):
        q = q_all[i]
        pin.forwardKinematics(rob.model, rob.data, q)
        pin.updateFramePlacements(rob.model, rob.data)
        quat[i] = quaternion_xyzw(rob.data.oMf[rob.frame_id].rotation)
        J = pin.computeFrameJacobian(rob.model, rob.data, q, rob.frame_id, pin.LOCAL_WORLD_ALIGNED)
        omega[i] = J[3:6] @ v_all[i]
    # keep the quaternion sign continuous (q and -q are the same rotation)
    flip = np.concatenate(([False], np.einsum("ij,ij->i", quat[1:], quat[:-1]) < 0))
    quat[np.cumsum(flip) % 2 == 1] *= -1.0
    q_ref = np.tile(quaternion_xyzw(scenario.R_ref), (n, 1))
    zeros3 = np.zeros((n, 3))
    masses = np.asarray(res.masses, float)
    rot = np.ones((n, 3))
    M6 = np.column_stack([np.tile(masses, (n, 1)), mo * rot])
    K6 = np.column_stack([res.k, ko * rot])
    D6 = np.column_stack([res.d, do * rot])
    k_des = res.meta.get("k_des") if isinstance(res.meta, dict) else None
    if k_des is not None:
        kd = np.asarray(k_des, float)
        kd = np.tile(kd[:, None], (1, 3)) if kd.ndim == 1 else kd
        zeta = np.array([scenario.problem.axes[a].damping_ratio or 0.0 for a in ("x", "y", "z")])
        dd = 2.0 * zeta * np.sqrt(kd * masses)
    else:
        des = scenario.problem.desired_profile()
        kd = np.column_stack([des.axes[a].k for a in ("x", "y", "z")])
        dd = np.column_stack([des.axes[a].d for a in ("x", "y", "z")])
    f6 = res.out("f")
    return {
        "desired_pose": np.column_stack([res.p_ref, q_ref]),
        "desired_velocity": np.column_stack([res.v_ref, zeros3]),
        "desired_acceleration": np.column_stack([scenario.a_ref, zeros3]),
        "desired_inertia": _diag36(M6),
        "desired_damping": _diag36(np.column_stack([dd, do * rot])),
        "desired_stiffness": _diag36(np.column_stack([kd, ko * rot])),
        "pose": np.column_stack([res.out("p"), quat]),
        "velocity": np.column_stack([res.out("v"), omega]),
        "acceleration": np.zeros((n, 6)),
        "wrench": -f6,
        "rendered_inertia": _diag36(M6),
        "rendered_damping": _diag36(D6),
        "rendered_stiffness": _diag36(K6),
    }


def write_sim_bag(out: str | Path, res, scenario, storage: str = "sqlite3", start_ns: int = DEFAULT_START_NS) -> int:
    """Write a simulated run as the controller's ``~/status`` bag (:func:`sim_state_rows`).

    Parameters
    ----------
    out : str or Path
        The rosbag2 directory to create.
    res : SimResult
        The run (:class:`vicopt.sim.run.SimResult`); times [s] from 0.
    scenario : Scenario
        Its problem name is recorded; the rows use its model.
    storage : {"sqlite3", "mcap"}, optional
        The bag's storage plugin.
    start_ns : int, optional
        Stamp of t = 0 [ns since the epoch].

    Returns
    -------
    int
        Number of messages written.
    """
    stamps = int(start_ns) + np.rint(np.asarray(res.t) * 1e9).astype(np.int64)
    custom = {"vicopt.method": str(res.method), "vicopt.trigger": str(res.trigger),
              "vicopt.problem": str(scenario.problem.name)}
    return write_state_bag(out, stamps, sim_state_rows(res, scenario), storage=storage, frame_id="world",
                           custom_data=custom)
