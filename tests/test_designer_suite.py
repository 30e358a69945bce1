"""A sample of the seeded random-problem suite (benchmarks/random_problems.py): every class of
issue 9 (random steps, explicit damping, transitions near the ends, edge cases, continuous CSV
profiles at 1-4 kHz), each problem in one of the modes v4, v2, v3, v4 free damping. Each result
must hold the checker's certificate and track no worse than the online filter. The full suite
(200 problems x 4 modes) is ``benchmarks/solve.py --suite 200``."""

from __future__ import annotations

import pytest
from suite_util import by_id, rp


PER_CLASS = 8  # 40 problems: of each class, 8 spread over the sizes up to MAX_SIZE
MAX_SIZE = 12000  # samples x axes


def _sample(csv_dir):
    problems = rp.suite(csv_dir, count=200)
    chosen = []
    for cls in rp.CLASSES:
        mine = sorted((rp.samples(d) * len(d["axes"]), i, d) for i, (c, d) in enumerate(problems)
                      if c.split("/")[0] == cls and rp.samples(d) * len(d["axes"]) <= MAX_SIZE)
        picks = sorted({round(j * (len(mine) - 1) / (PER_CLASS - 1)) for j in range(PER_CLASS)})
        chosen += [(mine[j][1], mine[j][2]) for j in picks]
    return [(d, rp.MODES[i % len(rp.MODES)]) for i, d in sorted(chosen, key=lambda x: x[0])]


@pytest.fixture(scope="module")
def sample(tmp_path_factory):
    return _sample(tmp_path_factory.mktemp("suite_csv"))


def test_sample_covers_every_class_and_mode(sample):
    assert len(sample) >= 30 and all(rp.samples(d) * len(d["axes"]) <= MAX_SIZE for d, _ in sample)
    names = {d["name"].split("-")[2] for d, _ in sample}
    assert names == set(rp.CLASSES)
    assert {m for _, m in sample} == set(rp.MODES)


@pytest.mark.parametrize("j", range(len(rp.CLASSES) * PER_CLASS))
def test_sampled_problem_is_certified_and_never_worse_than_the_filter(sample, j):
    data, mode = sample[j]
    rec = rp.run_one(data, mode)
    if not rec["valid"]:  # V3 needs a positive desired damping
        assert mode == "v3" and "damping" in rec["error"]
        return
    assert rec["success"], rec["detail"]
    assert rec["holds"], rec
    # never worse than the online filter (issue 9, deliverable 4): the plain comparison, also for
    # V2, where filter (19)'s output is not a feasible point of the design (docs/designer.md)
    assert rec["no_worse"], (rec["ise"], rec["ise_filter"], rec["filter_infeasible_axes"])
    assert rec["no_worse_feasible"], (rec["ise"], rec["ise_filter"], rec["filter_infeasible_axes"])
    assert rec["status"] in ("converged", "acceptable", "fallback", "filter")


@pytest.fixture(scope="module")
def by_name(tmp_path_factory):
    return {d["name"]: d for _, d in rp.suite(tmp_path_factory.mktemp("suite_named"), count=200)}


def test_interior_point_designs_r9_130_without_the_ipopt_fallback(by_name):
    # its l1 phase accepted steps of 1/128 with a full step admissible (the trial slacks followed
    # the Newton step below constraint values the trial point had reached), and the window fell
    # back to IPOPT (12.6 s CPU); with the slacks raised onto those values the interior point
    # designs it (docs/designer.md, measured figures)
    from vicopt.designer import design, resolve
    from vicopt.problem import problem_from_dict
    from vicopt.sampled import check_sampled

    problem = problem_from_dict(by_name["r9-130-steps"])
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert all(w.solver == "ipm" for a in res.axes.values() for w in a.windows)
    assert res.certificate.holds and check_sampled(res.profile, "v3-held").holds
    assert res.iterations < 150


def test_zero_damping_window_without_interior_is_designed(by_name):
    # damping ratio 0: (30) is -kdot >= 0 with a scale of 0 (no checker tolerance); the design's
    # last iterate must satisfy it exactly, not 3e-10 outside (which made the axis the filter's)
    from vicopt.designer import design, resolve
    from vicopt.problem import problem_from_dict

    problem = problem_from_dict(by_name["r9-078-edge-edge-zeta0"])
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert res.certificate.holds


#: seed 31's r31-153 (edge-zeta0): a fall to a level above the first one, damping ratio 0
R31_153 = {"name": "r31-153-edge-edge-zeta0", "beta": 8.63, "rate_hz": 500.0, "duration_s": 4.0,
           "axes": {"x": {"mass": 0.761, "stiffness": [[0, 3.805], [1.0, 50.0], [2.5, 13.140604467805518]],
                          "damping_ratio": 0.0}}}


def test_zero_damping_design_whose_odd_samples_rise_once_is_designed():
    # V4 with d = 0: (30) is -kdot >= 0 on the central differences, k_{n+1} <= k_{n-1}, exact
    # (scale 0); the design lifts its odd samples by 5e-5 N/m at sample 1 (allowed: the odd and
    # even samples are apart) and let them drift up by 1e-13 after the fall (relative -5.8e-17
    # per sample): the axis was the filter's output (status filter); each parity's running
    # minimum (axis.no_rise) keeps it a design
    import numpy as np

    from vicopt.designer import design, resolve
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict

    problem = problem_from_dict(R31_153)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.status.value in ("converged", "acceptable"), res.detail
    assert res.certificate.holds
    k = res.profile.axes["x"].k
    assert np.all(k[2:] <= k[:-2])
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())


def test_feasible_iterate_at_the_iteration_limit_is_kept_without_ipopt(by_name, monkeypatch):
    # the 1 -> 1e6 N/m step r9-133 at the inertia correction's former floor (1e-12 of the Newton
    # matrix's largest diagonal entry): the interior point ends at its iteration limit on a feasible
    # iterate; IPOPT from the same start failed there too (200 iterations, ~4 s) and the axis kept
    # the interior point's iterate: it is kept now without that run, certified, no worse. At the
    # floor 1e-20 (ipm.DELTA_MIN_FEASIBLE) the same window converges, acceptable, 1.5 % lower ISE
    from vicopt.designer import design, ipm, resolve
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict

    problem = problem_from_dict(by_name["r9-133-edge-edge-huge"])
    floor = ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    now = design(problem, resolve(problem, {"storage": "v4"}))
    assert now.status.value == "acceptable" and now.certificate.holds and now.ise <= floor
    monkeypatch.setattr(ipm, "DELTA_MIN_FEASIBLE", 1e-12)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    (win,) = res.axes["x"].windows
    assert res.status.value == "feasible" and win.solver == "ipm" and "IPOPT not tried" in win.detail
    assert res.certificate.holds
    assert now.ise < res.ise <= floor


def _wide_v4(problem_dict):
    from vicopt.designer import design, resolve
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict

    problem = problem_from_dict(problem_dict)
    res = design(problem, resolve(problem, {"storage": "v4"}))
    assert res.certificate.holds
    assert res.ise <= ise(filter_problem(problem, "v4-smooth"), problem.desired_profile())
    (win,) = res.axes["x"].windows
    assert win.solver == "ipm"
    return res, win


def test_wide_v4_window_from_the_coarse_grid_start_converges_without_the_crawl(tmp_path):
    # r73-108 (1 -> 1e6 -> 1 N/m): from the filter's output V4's wide window crawls (a front of
    # active (29), (30) moving by about one sample an iteration): `feasible` at the iteration limit
    # (window_solve.WIDE_V4_MAX_ITER), ISE 1.153 s; the optimum, ISE 0.7162 s, after 5,838. From the
    # coarse grid's start (window_solve.COARSE_STEP) acceptable at that optimum within 400
    # iterations (docs/designer.md, "Wide windows")
    from vicopt.designer import window_solve

    res, win = _wide_v4(by_id(tmp_path, 109, {"r73-108"}, seed=73)["r73-108"])
    assert res.status.value == "acceptable", res.detail
    assert "coarse-grid start" in win.detail and "filter's output" not in win.detail
    assert win.iterations <= 400 < window_solve.WIDE_MAX_ITER
    assert abs(res.ise - 0.7162) < 1e-3


def test_wide_v4_crawl_from_the_filter_output_without_the_coarse_start(by_name, monkeypatch):
    # r9-158: without the coarse start (COARSE_STEP = 0: the filter's output) the window crawls to
    # 1,085 iterations, past the other wide windows' limit WIDE_MAX_ITER; from it, within 400,
    # at the same optimum (the window's objective to 1e-6)
    from vicopt.designer import window_solve

    now, fast = _wide_v4(by_name["r9-158-edge-edge-huge"])
    assert now.status.value == "acceptable" and "coarse-grid start" in fast.detail and fast.iterations <= 400
    monkeypatch.setattr(window_solve, "COARSE_STEP", 0)
    res, slow = _wide_v4(by_name["r9-158-edge-edge-huge"])
    assert res.status.value == "acceptable", res.detail
    assert "coarse-grid start" not in slow.detail
    assert window_solve.WIDE_MAX_ITER < slow.iterations <= window_solve.WIDE_V4_MAX_ITER
    assert abs(now.ise - res.ise) <= 1e-4 * res.ise


def test_wide_v4_window_leaves_a_coarse_start_that_does_not_help_early(tmp_path):
    # r263-108 (1 -> 1e6 -> 1 N/m, 500 Hz, a seed no change was measured on): from the coarse start
    # the window crawled to the iteration limit (window_solve.WIDE_V4_MAX_ITER), then the filter's
    # output ran its own 2,000 (7.7 s CPU against 3.3 s without the coarse start, the same ISE); the
    # fine solve from the coarse start gets COARSE_FINE_MAX_ITER iterations before the filter's start
    from vicopt.designer import window_solve

    res, win = _wide_v4(by_id(tmp_path, 109, {"r263-108"}, seed=263)["r263-108"])
    assert "coarse-grid start" in win.detail and "then from the filter's output" in win.detail
    assert win.iterations <= window_solve.COARSE_FINE_MAX_ITER + window_solve.WIDE_V4_MAX_ITER
    assert abs(res.ise - 1.09819) < 1e-4
