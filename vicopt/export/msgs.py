"""ROS 2 message types of ICube's ``cartesian_control_msgs``, as .msg text, and the typestore.

The field lists (type, name, order) are those of the package ``cartesian_control_msgs`` in
ICube-Robotics/cartesian_controllers_ros2 (``msg/*.msg``), recorded in
docs/export.md and docs/audit.md. Only these types are registered from text;
``std_msgs``, ``geometry_msgs`` and ``builtin_interfaces`` come from the ``rosbags`` typestore of
the chosen ROS 2 distribution, so their definitions (and hashes) are the distribution's own.
A bag written with this typestore stores the full definitions of every type it uses, so that a
reader without ROS (``rosbags``' AnyReader, or ``ros2 bag`` without the package built) can
decode it.
"""

from __future__ import annotations

from typing import Dict

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ..errors import InputError

PACKAGE = "cartesian_control_msgs"
COMPLIANT_FRAME_TRAJECTORY = f"{PACKAGE}/msg/CompliantFrameTrajectory"
CARTESIAN_TRAJECTORY_POINT = f"{PACKAGE}/msg/CartesianTrajectoryPoint"
CARTESIAN_COMPLIANCE = f"{PACKAGE}/msg/CartesianCompliance"
KEY_VALUES = f"{PACKAGE}/msg/KeyValues"
#: The state the controller publishes on ``~/status`` once per control cycle (read by ``vicopt audit``).
VIC_CONTROLLER_STATE = f"{PACKAGE}/msg/VicControllerState"

#: .msg text of the message types (fields in the package's order).
MSG_TEXT: Dict[str, str] = {
    CARTESIAN_TRAJECTORY_POINT: (
        "std_msgs/Header header\n"
        "geometry_msgs/Pose pose\n"
        "geometry_msgs/Twist velocity\n"
        "geometry_msgs/Accel acceleration\n"
        "geometry_msgs/Wrench wrench\n"
        "builtin_interfaces/Duration time_from_start\n"
    ),
    CARTESIAN_COMPLIANCE: (
        "std_msgs/Header header\n"
        "# 6x6 matrices, row-major, axes x, y, z, rx, ry, rz (36 values each)\n"
        "std_msgs/Float64MultiArray inertia\n"
        "std_msgs/Float64MultiArray damping\n"
        "std_msgs/Float64MultiArray stiffness\n"
    ),
    COMPLIANT_FRAME_TRAJECTORY: (
        "std_msgs/Header header\n"
        "cartesian_control_msgs/CartesianTrajectoryPoint[] cartesian_trajectory_points\n"
        "cartesian_control_msgs/CartesianCompliance[] compliance_at_points\n"
    ),
    KEY_VALUES: (
        "std_msgs/Header header\n"
        "string[] keys\n"
        "float64[] values\n"
    ),
    VIC_CONTROLLER_STATE: (
        "std_msgs/Header header\n"
        "std_msgs/String control_mode\n"
        "geometry_msgs/Pose desired_pose\n"
        "geometry_msgs/Twist desired_velocity\n"
        "geometry_msgs/Accel desired_acceleration\n"
        "std_msgs/Float64MultiArray desired_inertia\n"
        "std_msgs/Float64MultiArray desired_damping\n"
        "std_msgs/Float64MultiArray desired_stiffness\n"
        "geometry_msgs/Pose pose\n"
        "geometry_msgs/Twist velocity\n"
        "geometry_msgs/Accel acceleration\n"
        "geometry_msgs/Wrench wrench\n"
        "std_msgs/Float64MultiArray rendered_inertia\n"
        "std_msgs/Float64MultiArray rendered_damping\n"
        "std_msgs/Float64MultiArray rendered_stiffness\n"
        "geometry_msgs/Twist robot_command_twist\n"
        "float64[] joint_command_position\n"
        "float64[] joint_command_velocity\n"
        "float64[] joint_command_acceleration\n"
        "float64[] joint_command_effort\n"
        "std_msgs/Float64MultiArray natural_inertia\n"
        "cartesian_control_msgs/KeyValues diagnostic_data\n"
    ),
}

#: ROS 2 distributions offered for the std/geometry message definitions.
DISTROS: Dict[str, Stores] = {
    "humble": Stores.ROS2_HUMBLE,
    "iron": Stores.ROS2_IRON,
    "jazzy": Stores.ROS2_JAZZY,
}
DEFAULT_DISTRO = "jazzy"


def make_typestore(distro: str = DEFAULT_DISTRO) -> Typestore:
    """A rosbags typestore of ``distro`` with the cartesian_control_msgs types registered."""
    if distro not in DISTROS:
        raise InputError("--ros-distro", distro, f"must be one of {', '.join(DISTROS)}")
    store = get_typestore(DISTROS[distro])
    types = {}
    for name, text in MSG_TEXT.items():
        types.update(get_types_from_msg(text, name))
    store.register(types)
    return store
