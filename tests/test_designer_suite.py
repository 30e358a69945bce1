"""A sample of the seeded random-problem suite (benchmarks/random_problems.py): every class of
issue 9 (random steps, explicit damping, transitions near the ends, edge cases, continuous CSV
profiles at 1-4 kHz), each problem in one of the modes v4, v2, v3, v4 free damping. Each result
must hold the checker's certificate and track no worse than the online filter. The full suite
(200 problems x 4 modes) is ``benchmarks/solve.py --suite 200``."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "random_problems", Path(__file__).resolve().parents[1] / "benchmarks" / "random_problems.py")
rp = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(rp)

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
