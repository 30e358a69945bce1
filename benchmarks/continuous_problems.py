"""Seeded random continuous desired profiles, one generator for the benchmark and the tests.

Each problem: 1-3 axes, 200 Hz - 2 kHz, 1-5 s, beta in [1, min(100, rate/2)] [1/s], a stiffness
that is piecewise linear through random knots, a sum of sinusoids (log scale) or a random walk
(log scale), with damping by ratio, affine in k, or an independent exponential ramp; built with
``Problem.from_arrays``. ``benchmarks/continuous_filters.py`` runs 1,500 of them (seeds
1000-2499), ``tests/test_desired_profiles.py`` 40 drawn from the same seeds.
"""

from __future__ import annotations

import numpy as np

from vicopt.problem import Problem

#: Seeds of the benchmark's default run (``--seed 1000 --count 1500``).
SEEDS = range(1000, 2500)


def random_problem(rng: np.random.Generator) -> Problem:
    """One random continuous problem drawn from ``rng`` (the module docstring's family)."""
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
