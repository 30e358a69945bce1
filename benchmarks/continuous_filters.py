"""Online filters on seeded random continuous desired profiles, checked by the checker (issue 9:
"a continuously varying desired profile must work and stay certified").

The problems are those of benchmarks/continuous_problems.py (1-3 axes, 200 Hz - 2 kHz, 1-5 s,
piecewise-linear, sinusoidal or random-walk stiffness; damping by ratio, affine in k or
independent), which tests/test_desired_profiles.py samples too. The v4-smooth output is
checked under V4; the v2 output (filter (19)) under V2 with the problem's alpha (the one it runs
with) and, for information, with the profile's own alpha alone.

Run: .venv/bin/python benchmarks/continuous_filters.py [--count 1500] [--seed 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from continuous_problems import random_problem
from vicopt.conditions import check
from vicopt.filters import filter_problem


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=1500)
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args()
    fails = {"v4-smooth / V4": 0, "v2 / V2 (problem alpha)": 0, "v2 / V2 (own alpha only)": 0}
    samples = 0
    t0 = time.perf_counter()
    for seed in range(args.seed, args.seed + args.count):
        pb = random_problem(np.random.default_rng(seed))
        samples += (pb.n_intervals + 1) * len(pb.axes)
        if not check(filter_problem(pb, "v4-smooth"), "v4").holds:
            fails["v4-smooth / V4"] += 1
            print(f"  seed {seed}: v4-smooth fails V4")
        v2 = filter_problem(pb, "v2")
        if not check(v2, "v2", alpha=pb.alpha()).holds:
            fails["v2 / V2 (problem alpha)"] += 1
            print(f"  seed {seed}: v2 fails V2 with the problem's alpha")
        if not check(v2, "v2").holds:
            fails["v2 / V2 (own alpha only)"] += 1
    print(f"{args.count} random continuous problems (seeds {args.seed}..{args.seed + args.count - 1}), "
          f"{samples} axis-samples, {time.perf_counter() - t0:.1f} s")
    for key, n in fails.items():
        print(f"  {key}: {args.count - n} of {args.count} hold")


if __name__ == "__main__":
    main()
