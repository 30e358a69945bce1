"""Online filters on seeded random continuous desired profiles, checked by the checker (issue 9:
"a continuously varying desired profile must work and stay certified").

Each problem: 1-3 axes, 200 Hz - 2 kHz, 1-5 s, beta in [1, min(100, rate/2)], a stiffness
that is piecewise linear through random knots, a sum of sinusoids (log scale) or a random walk
(log scale), with damping by ratio, affine in k, or an independent exponential ramp; built with
``Problem.from_arrays``. The v4-smooth output is checked under V4; the v2 output (filter (19))
under V2 with the problem's alpha (the one it runs with) and, for information, with the
profile's own alpha alone.

Run: .venv/bin/python benchmarks/continuous_filters.py [--count 1500] [--seed 1000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from vicopt.conditions import check
from vicopt.filters import filter_problem
from vicopt.problem import Problem


def random_problem(rng: np.random.Generator) -> Problem:
    rate = float(rng.choice([200, 500, 1000, 2000]))
    dur = float(rng.uniform(1, 5))
    t = np.arange(int(round(dur * rate)) + 1) / rate
    beta = float(rng.uniform(1, min(100, 0.5 * rate)))
    kind = int(rng.integers(3))
    axes = {}
    for name in rng.choice(["x", "y", "z"], size=int(rng.integers(1, 4)), replace=False):
        m = float(np.exp(rng.uniform(np.log(0.5), np.log(20))))
        if kind == 0:
            knots = np.r_[0.0, np.sort(rng.uniform(0, dur, int(rng.integers(1, 11)))), dur]
            k = np.interp(t, knots, np.exp(rng.uniform(0, np.log(5000), knots.size)))
        elif kind == 1:
            s = sum(rng.uniform(0.1, 1.5) * np.sin(2 * np.pi * rng.uniform(0.05, 3) * t + rng.uniform(0, 6.3))
                    for _ in range(int(rng.integers(1, 4))))
            k = rng.uniform(5, 500) * np.exp(s)
        else:
            inc = rng.normal(0, rng.uniform(0.001, 0.05), t.size)
            inc[0] = 0.0
            k = rng.uniform(5, 500) * np.exp(np.cumsum(inc))
        rule = int(rng.integers(3))
        spec = {"mass": m, "stiffness": k}
        if rule == 0:
            spec["damping_ratio"] = float(rng.uniform(0.05, 1.5))
        elif rule == 1:
            spec["damping"] = rng.uniform(0.1, 5) + rng.uniform(0, 0.5) * k
        else:
            spec["damping"] = np.exp(np.interp(t, [0, dur], rng.uniform(-1, 4, 2)))
        axes[str(name)] = spec
    return Problem.from_arrays("random-continuous", rate, beta, axes)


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
