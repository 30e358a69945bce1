"""Shared test helpers: random valid problems (hypothesis strategies) and small builders."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from vicopt.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"

settings.register_profile("vicopt", derandomize=True, database=None, deadline=None, max_examples=40,
                          print_blob=True,
                          suppress_health_check=[HealthCheck.large_base_example, HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.load_profile("vicopt")


def native_built_afresh(tmp_path_factory, build):
    """``build()`` (:func:`vicopt.designer.native.kernels` or ``banded``) with no library loaded
    yet and a new private cache, so its C library is compiled afresh (module fixtures: once per
    test module); the loaded libraries and the environment are restored after."""
    from vicopt.designer import native

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(native, "_LOADED", {})
        mp.setattr(native, "_FAILED", set())
        mp.setenv("VICOPT_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
        mp.delenv("VICOPT_REPLAY", raising=False)
        built = build()
    assert built is not None
    return built


@pytest.fixture(scope="session")
def paper_problem():
    from vicopt.problem import load_problem
    return load_problem(PROBLEMS / "paper_1d.yaml")


def levels(draw, n, lo, hi):
    """n log-uniform values in [lo, hi], consecutive ones distinct."""
    out = []
    while len(out) < n:
        v = float(np.round(np.exp(draw(st.floats(np.log(lo), np.log(hi)))), 3))
        if not out or abs(v - out[-1]) > 1e-3 * max(v, out[-1]):
            out.append(v)
    return out


@st.composite
def random_problems(draw, max_axes=3, explicit_damping=True, damping_follows_stiffness=False):
    """Valid problem dicts: 1..max_axes axes, 2..5 levels each, short horizons (fast tests).

    With ``damping_follows_stiffness`` explicit damping levels are an increasing function of the
    stiffness levels (d = c k^p), the paper's setting (damping never moves against stiffness).
    """
    rate = draw(st.sampled_from([200, 500, 1000]))
    duration = draw(st.floats(2.0, 5.0))
    beta = draw(st.floats(1.0, min(60.0, 0.5 * rate)))
    names = draw(st.lists(st.sampled_from(["x", "y", "z", "rx", "ry", "rz"]), min_size=1,
                          max_size=max_axes, unique=True))
    axes = {}
    for name in names:
        n = draw(st.integers(2, 5))
        ks = levels(draw, n, 1.0, 5000.0)
        ts = sorted(draw(st.lists(st.floats(0.05, duration - 0.05), min_size=n - 1, max_size=n - 1,
                                  unique=True)))
        ts = [0.0] + [float(np.round(t, 4)) for t in ts]
        # a breakpoint applies from the first sample at or after it: two on one sample are refused
        if len({int(np.ceil(t * rate - 1e-9)) for t in ts}) != len(ts):
            ts = [0.0] + [duration * (i + 1) / (n + 1) for i in range(n - 1)]
        ax = {"mass": float(np.round(draw(st.floats(0.5, 50.0)), 3)),
              "stiffness": [[t, k] for t, k in zip(ts, ks, strict=True)]}
        if explicit_damping and draw(st.booleans()):
            if damping_follows_stiffness:
                c, pw = draw(st.floats(0.05, 5.0)), draw(st.floats(0.2, 1.0))
                ds = [float(np.round(c * kk**pw, 4)) for kk in ks]
            else:
                ds = levels(draw, n, 0.5, 500.0)
            ax["damping"] = [[t, d] for t, d in zip(ts, ds, strict=True)]
        else:
            ax["damping_ratio"] = float(np.round(draw(st.floats(0.05, 2.0)), 3))
        axes[name] = ax
    return {"name": "random", "rate_hz": rate, "duration_s": float(np.round(duration, 3)),
            "beta": float(np.round(beta, 3)), "axes": axes}


def make_problem(data: dict):
    return problem_from_dict(data)


def run_cli(capsys, argv):
    """``vicopt ARGV`` in this process: (exit status, stdout, stderr); argparse's exit is caught."""
    from vicopt.cli import main
    try:
        rc = main([str(a) for a in argv])
    except SystemExit as exc:  # argparse errors: one line, exit 2
        rc = exc.code
    cap = capsys.readouterr()
    return rc, cap.out, cap.err


def window_model(held: bool = True, **kw):
    """A small axis window's constants (transcription.WindowModel): 2 kg, 500 Hz, k in
    [10, 100] N/m, the damping-ratio rule d = 1.3 sqrt(k) (``free=...`` via ``damping``), with the
    held V3 bounds of V4 (``held``; without: the model's defaults, no held rows); ``kw`` replaces
    any field."""
    from vicopt.designer.transcription import DampingRule, WindowModel

    base = dict(storage="v4", mass=2.0, dt=2e-3, alpha=0.5, k_lo=10.0, dk=90.0,
                damping=DampingRule(free=False, c=1.3), d_lo=1.0, dd=20.0, b_ref=20.0, k_max=100.0,
                d_max=21.0, rho=1e-6, w_d=0.1)
    if held:
        base.update(held_cap=0.01, held_eps=0.05)
    base.update(kw)
    return WindowModel(**base)
