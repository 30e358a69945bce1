"""Storage functions and port variables (vicopt.storage) against hand-computed values, and the
Profile type's refusal of a period it does not have."""

import numpy as np
import pytest

from vicopt.errors import InputError
from vicopt.profile import AxisProfile, Profile
from vicopt.storage import PORT_STORAGES, port_b, port_variable, storage_balance, storage_value


def test_port_parameter_of_each_storage():
    d = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(port_b("v1", d, 4.0, 0.5), [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(port_b("v2", d, 4.0, 0.5), [2.0, 2.0, 2.0])  # alpha m
    np.testing.assert_array_equal(port_b("v4", d, 4.0, 0.5), d)
    with pytest.raises(ValueError, match="v3"):
        port_b("v3", d, 4.0, 0.5)


def test_storage_values_by_hand():
    # e = 0.2 m, edot = -0.5 m/s, k = 30 N/m, d = 4 N s/m, m = 2 kg, alpha = 1.5 1/s, ddot = 1 N/m
    e, ed, k, d, m, a, dd = 0.2, -0.5, 30.0, 4.0, 2.0, 1.5, 1.0
    v1 = 0.5 * 2 * 0.25 + 0.5 * 30 * 0.04                         # 0.25 + 0.6
    r2 = -0.5 + 1.5 * 0.2                                           # -0.2
    v2 = 0.5 * 2 * r2**2 + 0.5 * (30 + 1.5 * 4 - 2.25 * 2) * 0.04   # 0.04 + 0.63
    v4 = 0.5 * 2 * 0.25 + 4 * 0.2 * -0.5 + 0.5 * (30 + 8 - 1) * 0.04  # 0.25 - 0.4 + 0.74
    got = {s: float(storage_value(s, e, ed, k, d, m, a, dd)) for s in PORT_STORAGES}
    assert got == pytest.approx({"v1": 0.85, "v2": 0.67, "v4": 0.59}, rel=1e-14)
    assert (v1, v2, v4) == pytest.approx((0.85, 0.67, 0.59), rel=1e-14)
    assert float(port_variable(e, ed, port_b("v4", np.array(d), m, a), m)) == pytest.approx(-0.5 + 2 * 0.2)


def test_storage_balance_of_a_constant_power():
    # supplied power 2 W for 3 s, storage rising by 5 J: balance 6 - 5 = 1 J at the end
    t = np.linspace(0.0, 3.0, 31)
    B = storage_balance(t, np.full(31, 0.5), np.full(31, 4.0), 5.0 * t / 3.0)
    assert B[0] == 0.0 and B[-1] == pytest.approx(1.0, rel=1e-12)


def test_one_sample_profile_has_no_period():
    p = Profile(t=np.zeros(1), axes={"x": AxisProfile(k=np.ones(1), d=np.ones(1), mass=1.0)})
    with pytest.raises(InputError, match="sample period"):
        _ = p.dt
    assert Profile(t=np.array([0.0, 0.002]), axes={}).dt == 0.002
