"""ROS 2 bag export: read back by rosbags' reader (types from the bag only) and by an
independent CDR decoder over the raw sqlite3 file; every value compared exactly."""

from __future__ import annotations

import sqlite3
import struct
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from conftest import PROBLEMS, make_problem
from vicopt.errors import InputError
from vicopt.export.rosbag import (DEFAULT_TOPIC, DEFAULT_UNNAMED_AXES, AxisDefault, compliance_arrays,
                                  write_bag)
from vicopt.filters import filter_problem
from vicopt.problem import load_problem
from vicopt.profile import AXIS_ORDER

SMALL = {"name": "small-rot", "rate_hz": 250, "duration_s": 1.2, "beta": 20,
         "axes": {"z": {"mass": 3.0, "stiffness": [[0, 300], [0.3, 900], [0.8, 400]], "damping_ratio": 0.7},
                  "ry": {"mass": 0.05, "stiffness": [[0, 5], [0.5, 12]], "damping": [[0, 0.4], [0.5, 0.9]]}}}


def _expected(profile, unnamed=None):
    """The 6x6 matrices built directly from the profile (diagonal), row-major."""
    defaults = {**DEFAULT_UNNAMED_AXES, **(unnamed or {})}
    n = profile.n_samples
    mats = {key: np.zeros((n, 6, 6)) for key in ("inertia", "damping", "stiffness")}
    for i, axis in enumerate(AXIS_ORDER):
        if axis in profile.axes:
            ax = profile.axes[axis]
            mats["inertia"][:, i, i], mats["damping"][:, i, i], mats["stiffness"][:, i, i] = ax.mass, ax.d, ax.k
        else:
            dv = defaults[axis]
            mats["inertia"][:, i, i], mats["damping"][:, i, i], mats["stiffness"][:, i, i] = (
                dv.mass, dv.damping, dv.stiffness)
    return {key: v.reshape(n, 36) for key, v in mats.items()}


def _read_anyreader(path: Path):
    """All messages with rosbags' AnyReader, which builds its types from the bag's stored
    definitions only (no default typestore given)."""
    with AnyReader([path]) as reader:
        conns = [(c.topic, c.msgtype) for c in reader.connections]
        msgs = [(ts, reader.deserialize(raw, c.msgtype)) for c, ts, raw in reader.messages()]
    return conns, msgs


# ------------------------------------------------------------------ independent CDR decoder
class _Cdr:
    """Little-endian CDR (XCDR1) decoder, alignment relative to the body after the 4-byte header."""

    def __init__(self, raw: bytes):
        assert raw[:2] == b"\x00\x01", raw[:4]  # CDR_LE encapsulation
        self.b, self.p = raw[4:], 0

    def _al(self, n):
        self.p += (-self.p) % n

    def u32(self):
        self._al(4)
        (v,) = struct.unpack_from("<I", self.b, self.p)
        self.p += 4
        return v

    def i32(self):
        self._al(4)
        (v,) = struct.unpack_from("<i", self.b, self.p)
        self.p += 4
        return v

    def f64s(self, n):
        self._al(8)
        v = struct.unpack_from(f"<{n}d", self.b, self.p)
        self.p += 8 * n
        return list(v)

    def string(self):
        n = self.u32()
        s = self.b[self.p:self.p + n - 1].decode()
        self.p += n
        return s

    def header(self):
        return (self.i32(), self.u32(), self.string())

    def matrix(self):
        dims = [(self.string(), self.u32(), self.u32()) for _ in range(self.u32())]
        offset = self.u32()
        return dims, offset, self.f64s(self.u32())


def _decode_frame(raw: bytes) -> dict:
    c = _Cdr(raw)
    out = {"header": c.header(), "points": [], "compliance": []}
    for _ in range(c.u32()):
        out["points"].append({"header": c.header(), "pose": c.f64s(7), "twist": c.f64s(6), "accel": c.f64s(6),
                              "wrench": c.f64s(6), "from_start": (c.i32(), c.u32())})
    for _ in range(c.u32()):
        out["compliance"].append({"header": c.header(), "inertia": c.matrix(), "damping": c.matrix(),
                                  "stiffness": c.matrix()})
    assert c.p == len(c.b), "trailing bytes"
    return out


# ------------------------------------------------------------------ tests
@pytest.fixture(scope="module")
def three_axis_bag(tmp_path_factory):
    problem = load_problem(PROBLEMS / "three_axis.yaml")
    profile = filter_problem(problem, "v4-smooth")
    path = tmp_path_factory.mktemp("bag") / "three_axis_bag"
    n = write_bag(path, profile, problem, frame_id="iiwa_base")
    return path, profile, n


def test_bag_read_back_with_stored_definitions_equals_profile(three_axis_bag):
    path, profile, n = three_axis_bag
    assert n == profile.n_samples
    conns, msgs = _read_anyreader(path)
    assert conns == [(DEFAULT_TOPIC, "cartesian_control_msgs/msg/CompliantFrameTrajectory")]
    assert len(msgs) == profile.n_samples
    exp = _expected(profile)
    stamps = np.array([ts for ts, _ in msgs])
    assert np.array_equal(stamps, np.arange(profile.n_samples, dtype=np.int64) * 2_000_000)  # 500 Hz
    for key in ("inertia", "damping", "stiffness"):
        got = np.array([getattr(m.compliance_at_points[0], key).data for _, m in msgs])
        assert got.shape == (profile.n_samples, 36)
        assert np.array_equal(got, exp[key]), key
    # the profile's own arrays, straight from the diagonal
    K = np.array([m.compliance_at_points[0].stiffness.data for _, m in msgs])
    D = np.array([m.compliance_at_points[0].damping.data for _, m in msgs])
    for i, axis in enumerate(("x", "y", "z")):
        assert np.array_equal(K[:, 7 * i], profile.axes[axis].k)
        assert np.array_equal(D[:, 7 * i], profile.axes[axis].d)
    for ts, m in msgs[:50] + msgs[-50:]:
        assert len(m.cartesian_trajectory_points) == 1 and len(m.compliance_at_points) == 1
        for h in (m.header, m.cartesian_trajectory_points[0].header, m.compliance_at_points[0].header):
            assert h.stamp.sec * 1_000_000_000 + h.stamp.nanosec == ts and h.frame_id == "iiwa_base"
        pt = m.cartesian_trajectory_points[0]
        assert pt.time_from_start.sec * 1_000_000_000 + pt.time_from_start.nanosec == ts
        p = pt.pose
        assert (p.position.x, p.position.y, p.position.z) == (0.0, 0.0, 0.0)
        assert (p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w) == (0.0, 0.0, 0.0, 1.0)
        lay = m.compliance_at_points[0].stiffness.layout
        assert [(d.label, d.size, d.stride) for d in lay.dim] == [("rows", 6, 36), ("cols", 6, 6)]


def test_bag_decoded_independently_from_sqlite(three_axis_bag):
    """No rosbags on the read side: sqlite3 rows and a hand-written CDR decoder."""
    path, profile, _ = three_axis_bag
    db = next(path.glob("*.db3"))
    con = sqlite3.connect(db)
    try:
        topics = con.execute("SELECT id, name, type, serialization_format FROM topics").fetchall()
        rows = con.execute("SELECT timestamp, data FROM messages ORDER BY timestamp").fetchall()
    finally:
        con.close()
    frame_type = "cartesian_control_msgs/msg/CompliantFrameTrajectory"
    assert [(t[1], t[2], t[3]) for t in topics] == [(DEFAULT_TOPIC, frame_type, "cdr")]
    assert len(rows) == profile.n_samples
    exp = _expected(profile)
    for n, (ts, raw) in enumerate(rows):
        msg = _decode_frame(bytes(raw))
        assert ts == n * 2_000_000
        assert msg["header"] == (ts // 10**9, ts % 10**9, "iiwa_base")
        (pt,), (comp,) = msg["points"], msg["compliance"]
        assert pt["pose"] == [0.0] * 6 + [1.0] and pt["twist"] == [0.0] * 6 and pt["wrench"] == [0.0] * 6
        assert pt["from_start"] == (ts // 10**9, ts % 10**9)
        for key in ("inertia", "damping", "stiffness"):
            dims, offset, data = comp[key]
            assert dims == [("rows", 6, 36), ("cols", 6, 6)] and offset == 0
            assert data == exp[key][n].tolist(), (n, key)


#: Field lists (type, name), in order, of the msg/*.msg files of cartesian_control_msgs
#: (ICube-Robotics/cartesian_controllers_ros2), typed here independently of vicopt/export/msgs.py.
INTERFACE = {
    "cartesian_control_msgs/msg/CompliantFrameTrajectory": [
        ("std_msgs/msg/Header", "header"),
        ("cartesian_control_msgs/msg/CartesianTrajectoryPoint[]", "cartesian_trajectory_points"),
        ("cartesian_control_msgs/msg/CartesianCompliance[]", "compliance_at_points")],
    "cartesian_control_msgs/msg/CartesianTrajectoryPoint": [
        ("std_msgs/msg/Header", "header"), ("geometry_msgs/msg/Pose", "pose"),
        ("geometry_msgs/msg/Twist", "velocity"), ("geometry_msgs/msg/Accel", "acceleration"),
        ("geometry_msgs/msg/Wrench", "wrench"), ("builtin_interfaces/msg/Duration", "time_from_start")],
    "cartesian_control_msgs/msg/CartesianCompliance": [
        ("std_msgs/msg/Header", "header"), ("std_msgs/msg/Float64MultiArray", "inertia"),
        ("std_msgs/msg/Float64MultiArray", "damping"), ("std_msgs/msg/Float64MultiArray", "stiffness")],
}


def _field_type(desc) -> str:
    """'pkg/msg/Name' or 'pkg/msg/Name[]' from a rosbags field description."""
    kind, arg = desc
    if kind.name == "NAME":
        return arg
    if kind.name == "SEQUENCE":
        return _field_type(arg[0]) + "[]"
    raise AssertionError(desc)


def test_bag_stores_the_message_definitions(three_axis_bag):
    """The definition text stored in the bag, parsed on its own, gives the interface's fields."""
    from rosbags.typesys import get_types_from_msg

    path, _, _ = three_axis_bag
    db = next(path.glob("*.db3"))
    con = sqlite3.connect(db)
    try:
        rows = con.execute("SELECT topic_type, encoding, encoded_message_definition "
                           "FROM message_definitions").fetchall()
    finally:
        con.close()
    ((topic_type, encoding, text),) = rows
    assert topic_type == "cartesian_control_msgs/msg/CompliantFrameTrajectory" and encoding == "ros2msg"
    types = get_types_from_msg(text, topic_type)
    for name, fields in INTERFACE.items():
        got = [(_field_type(desc), fname) for fname, desc in types[name][1]]
        assert got == fields, name
    for dep in ("std_msgs/msg/Header", "geometry_msgs/msg/Pose", "std_msgs/msg/Float64MultiArray",
                "builtin_interfaces/msg/Duration", "std_msgs/msg/MultiArrayDimension"):
        assert dep in types, dep


@pytest.mark.parametrize("storage,version,distro", [("mcap", 9, "jazzy"), ("sqlite3", 8, "humble")])
def test_bag_variants_unnamed_axes_pose_and_start(tmp_path, storage, version, distro):
    problem = make_problem(SMALL)
    profile = filter_problem(problem, "v4-smooth")
    unnamed = {"x": AxisDefault(2.0, 50.0, 7.0)}
    pose = (0.4, -0.1, 0.3, 0.0, 1.0, 0.0, 0.0)
    start_ns = 1_700_000_000_123_456_789
    path = tmp_path / "bag"
    write_bag(path, profile, problem, storage=storage, version=version, distro=distro, start_ns=start_ns,
              pose=pose, unnamed=unnamed, time_from_start="zero", topic="/vic/ref")
    conns, msgs = _read_anyreader(path)
    assert conns[0][0] == "/vic/ref" and len(msgs) == profile.n_samples
    exp = _expected(profile, unnamed)
    for n, (ts, m) in enumerate(msgs):
        assert ts == start_ns + n * 4_000_000  # 250 Hz
        assert m.header.stamp.sec * 10**9 + m.header.stamp.nanosec == ts
        pt = m.cartesian_trajectory_points[0]
        assert (pt.time_from_start.sec, pt.time_from_start.nanosec) == (0, 0)
        p = pt.pose
        assert (p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                p.orientation.w) == pose
        for key in ("inertia", "damping", "stiffness"):
            assert np.array_equal(getattr(m.compliance_at_points[0], key).data, exp[key][n])
    # x from --unnamed-axis, y from the defaults, rz default rotation values
    m0 = msgs[0][1].compliance_at_points[0]
    assert m0.stiffness.data[0] == 50.0 and m0.inertia.data[7] == 5.0 and m0.stiffness.data[35] == 2.0


def test_compliance_arrays_are_diagonal_in_axis_order():
    problem = make_problem(SMALL)
    profile = filter_problem(problem, "v4")
    M, D, K = compliance_arrays(profile)
    for arr in (M, D, K):
        off = arr.reshape(-1, 6, 6).copy()
        for i in range(6):
            off[:, i, i] = 0.0
        assert not off.any()
    assert np.array_equal(K[:, 14], profile.axes["z"].k) and np.array_equal(K[:, 28], profile.axes["ry"].k)
    assert np.array_equal(M[:, 28], np.full(profile.n_samples, 0.05))
    d = DEFAULT_UNNAMED_AXES["x"]
    assert d.damping == pytest.approx(2 * 0.9 * np.sqrt(5 * 200))


@pytest.mark.parametrize("kwargs,field", [
    (dict(topic="/bad topic"), "--topic"), (dict(topic="/a/1b"), "--topic"),
    (dict(storage="rosbag1"), "--bag-storage"), (dict(version=5), "--bag-version"),
    (dict(pose=(0, 0, 0, 0, 0, 0, 2.0)), "--pose"), (dict(distro="noetic"), "--ros-distro"),
    (dict(time_from_start="later"), "--time-from-start")])
def test_bad_bag_options_write_nothing(tmp_path, kwargs, field):
    problem = make_problem(SMALL)
    profile = filter_problem(problem, "v4-smooth")
    with pytest.raises(InputError) as exc:
        write_bag(tmp_path / "bag", profile, problem, **kwargs)
    assert exc.value.field == field
    assert list(tmp_path.iterdir()) == []


def test_existing_output_is_refused_and_untouched(tmp_path):
    problem = make_problem(SMALL)
    profile = filter_problem(problem, "v4-smooth")
    out = tmp_path / "bag"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(InputError):
        write_bag(out, profile, problem)
    assert [p.name for p in tmp_path.iterdir()] == ["bag"] and (out / "keep.txt").read_text() == "mine"


def test_quaternion_of_rotation_matrices():
    """Against the rotation built back from the quaternion (all four branches of the formula)."""
    from vicopt.export.rosbag import quaternion_xyzw

    def matrix(q):
        x, y, z, w = q
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])

    rng = np.random.default_rng(5)
    qs = [np.array(q, float) for q in ([0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0])]
    qs += [q / np.linalg.norm(q) for q in rng.normal(size=(50, 4))]
    for q in qs:
        got = quaternion_xyzw(matrix(q))
        assert got[3] >= 0 and abs(np.linalg.norm(got) - 1) < 1e-15
        assert np.allclose(matrix(got), matrix(q), atol=1e-12, rtol=0)
        assert np.allclose(got, q if q[3] >= 0 else -q, atol=1e-12, rtol=0) or q[3] == 0


def test_bag_of_a_problem_with_a_trajectory_carries_the_simulated_reference(tmp_path):
    """needle_insertion.yaml: pose, velocity, acceleration are vicopt simulate's reference."""
    from vicopt.export.rosbag import quaternion_xyzw
    from vicopt.sim.scenario import build_scenario

    problem = load_problem(PROBLEMS / "needle_insertion.yaml")
    profile = filter_problem(problem, "v4-smooth")
    with pytest.raises(InputError):
        write_bag(tmp_path / "refused", profile, problem, pose=(0, 0, 0, 0, 0, 0, 1))
    path = tmp_path / "needle"
    write_bag(path, profile, problem, frame_id="world")
    sc = build_scenario(problem)
    q = quaternion_xyzw(sc.R_ref)
    _, msgs = _read_anyreader(path)
    assert len(msgs) == profile.n_samples
    pos = np.array([[m.cartesian_trajectory_points[0].pose.position.x, m.cartesian_trajectory_points[0].pose.position.y,
                     m.cartesian_trajectory_points[0].pose.position.z] for _, m in msgs])
    vel = np.array([[m.cartesian_trajectory_points[0].velocity.linear.x,
                     m.cartesian_trajectory_points[0].velocity.linear.y,
                     m.cartesian_trajectory_points[0].velocity.linear.z] for _, m in msgs])
    acc_z = np.array([m.cartesian_trajectory_points[0].acceleration.linear.z for _, m in msgs])
    assert np.array_equal(pos, sc.p_ref) and np.array_equal(vel, sc.v_ref) and np.array_equal(acc_z, sc.a_ref[:, 2])
    o = msgs[1000][1].cartesian_trajectory_points[0].pose.orientation
    assert np.array_equal([o.x, o.y, o.z, o.w], q)
    # the tool z axis of the orientation is the insertion direction
    assert np.allclose(sc.R_ref[:, 2], problem.environment.direction)
    K = np.array([m.compliance_at_points[0].stiffness.data for _, m in msgs])
    assert np.array_equal(K[:, 14], profile.axes["z"].k)
