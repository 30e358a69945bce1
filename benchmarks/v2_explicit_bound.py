"""V3's V2-candidate bound on the explicit-damping problems of the random suite.

For each explicit-damping problem of a seed, the V3 design runs with the V2 candidate solved on
every axis that asks for it (``run.v2_objective_bound`` replaced by 0, as before the explicit
bound); per axis it prints the bound (``bounds.v2_objective_bound`` with no ``enough``), the V2
candidate's objective [s], their ratio, the best other candidate's objective (``enough``, what
``run`` compares the bound with) and whether the bound excludes the candidate. A bound above the
V2 objective is printed as INVALID (a bug); the last line counts the axes.

Run: .venv/bin/python benchmarks/v2_explicit_bound.py --seed 9 [--count 200] [--ids r9-086,r9-111]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import random_problems as rp

import vicopt.designer.bounds as bounds
import vicopt.designer.run as run
from vicopt.designer import design, resolve
from vicopt.designer.axis import objective_value
from vicopt.problem import problem_from_dict
from vicopt.profile import Profile


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=9)
    ap.add_argument("--count", type=int, default=200)
    ap.add_argument("--ids", default="", help="problem ids (r9-086,...); default every explicit one")
    args = ap.parse_args()
    ids = {s for s in args.ids.split(",") if s}
    inner_run = run._run
    state: dict = {}

    def spy(problem, storage, *a, **k):
        out = inner_run(problem, storage, *a, **k)
        if storage == "v2":
            state["v2"] = out[0]
        return out

    def zero(problem, name, opts, alpha, des, enough=np.inf, points=()):
        state["asked"][name] = (enough, alpha)
        return 0.0

    run._run, run.v2_objective_bound = spy, zero
    total = excluded = invalid = 0
    for _, data in rp.suite(tempfile.mkdtemp(), seed=args.seed, count=args.count):
        pid = "-".join(data["name"].split("-")[:2])
        if "explicit" not in data["name"] or (ids and pid not in ids):
            continue
        problem = problem_from_dict(data)
        opts = resolve(problem, {"storage": "v3", "damping": "coupled"})
        state.update(v2=None, asked={})
        design(problem, opts)
        if state["v2"] is None:
            continue
        t, desired = problem.times(), problem.desired_profile()
        for n, (enough, alpha) in state["asked"].items():
            value = objective_value(problem, Profile(t=t, axes={n: state["v2"].axes[n]}), opts, desired)
            c0 = time.process_time()
            bound = bounds.v2_objective_bound(problem, n, opts, alpha, desired.axes[n])
            cpu = time.process_time() - c0
            total += 1
            excluded += bound >= enough
            invalid += bound > value
            print(f"{pid} {n} N={len(desired.axes[n].k) - 1} bound {bound:.5g} V2 {value:.5g} ratio "
                  f"{bound / value:.3f} best other {enough:.5g} excludes {bound >= enough} ({cpu:.3f} s CPU)"
                  f"{'  INVALID' if bound > value else ''}", flush=True)
    print(f"seed {args.seed}: {total} axes, the bound excludes the V2 candidate on {excluded}, above it on {invalid}")


if __name__ == "__main__":
    main()
