"""robots/iiwa14.urdf against the parameters of docs/robot-parameters.md (Drake's iiwa 14 model)."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

URDF = Path(__file__).resolve().parents[1] / "robots" / "iiwa14.urdf"

# docs/robot-parameters.md, cross-check table: g(q) [N m] with g = 9.81 m/s^2 along -z, no payload, no armature.
GRAVITY_CASES = [
    (np.zeros(7), (-0.00, 0.02, 0.00, -0.00, 0.00, 0.00, 0.00)),
    (np.array([0, np.pi / 2, 0, 0, 0, 0, 0]), (0.00, -80.58, -0.85, 24.22, -0.71, -1.20, 0.00)),
    (np.deg2rad([0, 45, 0, -90, 0, 45, 0]), (-0.00, -56.12, -0.60, 16.28, -0.50, -0.00, 0.00)),
    (np.deg2rad([0, 30, 0, 60, 0, -60, 0]), (0.00, -15.45, -0.43, -12.71, 0.36, 1.20, 0.00)),
]


@pytest.fixture(scope="module")
def model():
    return pin.buildModelFromUrdf(str(URDF))


@pytest.mark.parametrize("q, expected", GRAVITY_CASES)
def test_gravity_torques_match_parameters_file(model, q, expected):
    data = model.createData()
    g = pin.computeGeneralizedGravity(model, data, q)
    # the table is rounded to 0.01 N m
    np.testing.assert_allclose(g, expected, atol=0.006)


def test_mass_matrix_diagonal_matches_parameters_file(model):
    data = model.createData()
    H = pin.crba(model, data, np.deg2rad([0, 45, 0, -90, 0, 45, 0]))
    np.testing.assert_allclose(np.diag(H), (2.540, 3.004, 0.858, 0.844, 0.018, 0.017, 0.001), atol=6e-4)


def test_flange_frame_and_joint_axes_at_zero(model):
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(7))
    flange = data.oMf[model.getFrameId("iiwa_link_ee_kuka")]
    np.testing.assert_allclose(flange.translation, (0, 0, 1.306), atol=1e-12)
    np.testing.assert_allclose(flange.rotation, np.eye(3), atol=1e-12)
    axes = [data.oMi[i].rotation[:, 2] for i in range(1, 8)]
    expected = [(0, 0, 1), (0, 1, 0), (0, 0, 1), (0, -1, 0), (0, 0, 1), (0, 1, 0), (0, 0, 1)]
    np.testing.assert_allclose(axes, expected, atol=1e-12)
    heights = [data.oMi[i].translation[2] for i in range(1, 8)]
    np.testing.assert_allclose(heights, (0.1575, 0.36, 0.5645, 0.78, 0.9645, 1.18, 1.261), atol=1e-12)


def test_limits_are_the_datasheet_values(model):
    np.testing.assert_array_equal(model.effortLimit, (320, 320, 176, 176, 110, 40, 40))
    np.testing.assert_allclose(np.rad2deg(model.velocityLimit), (85, 85, 100, 75, 130, 135, 135), atol=1e-9)
    np.testing.assert_allclose(np.rad2deg(model.upperPositionLimit), (170, 120, 170, 120, 170, 120, 175), atol=1e-8)
    assert sum(model.inertias[i].mass for i in range(1, 8)) == pytest.approx(25.61)
