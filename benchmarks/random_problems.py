"""A seeded suite of random designer problems covering the failure classes of issue 9.

``suite(seed, count)`` returns ``count`` (label, problem dict) pairs, the classes taken in turn:

- ``steps``: 1-3 axes, 2-5 levels up and down, damping by ratio, 250-1000 Hz, 2-20 s;
- ``explicit``: the same with explicit damping breakpoints, not collinear in (k, d), some at
  times where the stiffness does not change (coupled damping cannot be affine there);
- ``end``: a transition close to the end of the horizon or a level too short to settle,
  switches at the first or the last sample;
- ``edge``: damping ratio 0, a 1 -> 1e6 -> 1 N/m step, damping differing by 1 ulp at a
  recurring level (issue 9 class (d));
- ``continuous``: a sinusoidal or random smooth stiffness sampled at every grid point (what a
  CSV of a demonstration gives), d affine in k or by ratio, 1-4 kHz.

Every problem is valid input (the loader accepts it). Continuous profiles are written as one
breakpoint per sample (piecewise constant on the grid equals the samples).
"""

from __future__ import annotations

from typing import Dict, List, Tuple

import numpy as np

CLASSES = ("steps", "explicit", "end", "edge", "continuous")
AXES = ("x", "y", "z")


def _levels(rng, n: int) -> List[float]:
    out = [float(rng.uniform(2, 500))]
    for _ in range(n - 1):
        while True:
            v = float(np.exp(rng.uniform(np.log(2), np.log(800))))
            if abs(v - out[-1]) >= 0.2 * out[-1]:
                break
        out.append(round(v, 3))
    return out


def _times(rng, n: int, duration: float, rate: float, near_end: bool = False) -> List[float]:
    t = sorted(rng.uniform(0.05 * duration, 0.9 * duration, size=n - 1).tolist())
    if near_end:
        t[-1] = duration - float(rng.choice([0.0, 1.0 / rate, 2.0 / rate, 0.02, 0.1]))
    return [0.0] + [min(round(x * rate), int(duration * rate + 1e-9)) / rate for x in t]


def _strictly(ts: List[float], vals: List[float]) -> Tuple[List[float], List[float]]:
    out_t, out_v = [], []
    for t, v in zip(ts, vals, strict=True):
        if out_t and t <= out_t[-1]:
            continue
        out_t.append(t)
        out_v.append(v)
    return out_t, out_v


def _steps_axis(rng, duration, rate, explicit=False, near_end=False) -> Dict:
    n = int(rng.integers(2, 6))
    ts, ks = _strictly(_times(rng, n, duration, rate, near_end), _levels(rng, n))
    ax = {"mass": round(float(rng.uniform(0.5, 20)), 3), "stiffness": [[t, k] for t, k in zip(ts, ks, strict=True)]}
    if explicit:
        dts = sorted(set(ts) | set(float(round(x * rate) / rate) for x in rng.uniform(0, duration, size=2)))
        dts = [t for t in dts if t <= duration]
        ax["damping"] = [[t, round(float(rng.uniform(0.5, 60)), 3)] for t in dts]
    else:
        ax["damping_ratio"] = round(float(rng.uniform(0.05, 1.0)), 3)
    return ax


def _continuous_axis(rng, duration, rate) -> Dict:
    n = int(round(duration * rate))
    t = np.arange(n + 1) / rate
    lo, hi = float(rng.uniform(5, 50)), float(rng.uniform(100, 600))
    if rng.random() < 0.5:
        period = float(rng.uniform(1.0, 4.0))
        k = lo + (hi - lo) * 0.5 * (1 - np.cos(2 * np.pi * t / period))
    else:  # random smooth: a few cosine modes, clipped into [lo, hi]
        k = np.full_like(t, 0.5 * (lo + hi))
        for _ in range(4):
            f = float(rng.uniform(0.1, 1.5))
            k += 0.25 * (hi - lo) * float(rng.uniform(-1, 1)) * np.cos(2 * np.pi * f * t + float(rng.uniform(0, 6)))
        k = np.clip(k, lo, hi)
    k = np.round(k, 6)
    ax = {"mass": round(float(rng.uniform(1, 10)), 3),
          "stiffness": [[float(a), float(b)] for a, b in zip(t, k, strict=True)]}
    if rng.random() < 0.5:
        a, s = float(rng.uniform(1, 10)), float(rng.uniform(0.01, 0.2))
        ax["damping"] = [[float(a_), float(a + s * b)] for a_, b in zip(t, k, strict=True)]
    else:
        ax["damping_ratio"] = round(float(rng.uniform(0.1, 1.0)), 3)
    return ax


def _edge(rng, i: int) -> Tuple[str, Dict]:
    kind = i % 5
    base = {"beta": round(float(rng.uniform(5, 20)), 3)}
    f = round(float(np.exp(rng.uniform(-1, 1))), 4)  # scales stiffness levels and masses
    if kind == 0:  # damping ratio 0
        return "edge-zeta0", {**base, "rate_hz": 500.0, "duration_s": 4.0, "axes": {"x": {
            "mass": 2.0 * f, "stiffness": [[0, 10.0 * f], [1.0, 50.0], [2.5, 5.0 / f]], "damping_ratio": 0.0}}}
    if kind == 1:  # 1 -> 1e6 -> 1 N/m
        return "edge-huge", {**base, "rate_hz": 500.0, "duration_s": 4.0, "axes": {"x": {
            "mass": f, "stiffness": [[0, 1.0], [1.0, 1e6], [2.5, 1.0]], "damping_ratio": round(0.3 * f, 4)}}}
    if kind == 2:  # 1-ulp damping at a recurring level (issue 9 (d))
        return "edge-ulp", {"rate_hz": 100.0, "duration_s": 3.0, "beta": 10.0, "axes": {"x": {
            "mass": 1.0, "stiffness": [[0, 10.0], [0.05, 20.0], [0.1, 10.0]],
            "damping": [[0, 1.0], [0.05, 2.0], [0.1, 1.0000000000000002]]}}}
    if kind == 3:  # transitions at the first and the last sample
        rate = 250.0
        return "edge-first-last", {**base, "rate_hz": rate, "duration_s": 3.0, "axes": {"x": {
            "mass": 3.0 * f, "stiffness": [[0, 20.0], [1 / rate, 80.0 * f], [1.5, 30.0], [3.0, 90.0 / f]],
            "damping_ratio": 0.4}}}
    # damping changing while the stiffness stays, a damping drop to 0
    return "edge-damping-only", {**base, "rate_hz": 500.0, "duration_s": 4.0, "axes": {"x": {
        "mass": 2.0 * f, "stiffness": [[0, 40.0], [2.0, 120.0 * f]],
        "damping": [[0, 5.0], [1.0, 12.0 * f], [3.0, 0.0]]}}}


def suite(seed: int = 9, count: int = 200) -> List[Tuple[str, Dict]]:
    """``count`` (label, problem dict) pairs (see module docstring)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        cls = CLASSES[i % len(CLASSES)]
        name = f"r{seed}-{i:03d}-{cls}"
        if cls == "edge":
            label, data = _edge(rng, i // len(CLASSES))
            data = {"name": f"{name}-{label}", **data}
            out.append((f"{cls}/{label}", data))
            continue
        if cls == "continuous":
            rate = float(rng.choice([1000.0, 2000.0, 4000.0]))
            duration = float(rng.choice([2.0, 3.0, 4.0])) if rate > 1000 else round(float(rng.uniform(2, 8)), 3)
            axes = {a: _continuous_axis(rng, duration, rate) for a in AXES[: int(rng.integers(1, 3))]}
            beta = float(rng.uniform(5, 100))
        else:
            rate = float(rng.choice([250.0, 500.0, 1000.0]))
            duration = round(float(rng.uniform(2, 20)), 3)
            axes = {a: _steps_axis(rng, duration, rate, explicit=cls == "explicit", near_end=cls == "end")
                    for a in AXES[: int(rng.integers(1, 4))]}
            beta = float(rng.uniform(2, 50))
        data = {"name": name, "rate_hz": rate, "duration_s": round(duration, 3), "beta": beta, "axes": axes}
        out.append((cls, data))
    return out


def samples(data: Dict) -> int:
    return int(round(data["duration_s"] * data["rate_hz"])) + 1
