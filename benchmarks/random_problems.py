"""A seeded suite of random designer problems covering the failure classes of issue 9.

``suite(seed, count)`` returns ``count`` (label, problem dict) pairs, the classes taken in turn:

- ``steps``: 1-3 axes, 2-5 levels up and down, damping by ratio, 250-1000 Hz, 2-20 s;
- ``explicit``: the same with explicit damping breakpoints, not collinear in (k, d), some at
  times where the stiffness does not change (coupled damping cannot be affine there);
- ``end``: a transition close to the end of the horizon or a level too short to settle,
  switches at the first or the last sample;
- ``edge``: damping ratio 0, a 1 -> 1e6 -> 1 N/m step, damping differing by 1 ulp at a
  recurring level (issue 9 class (d));
- ``continuous``: a sinusoidal or random smooth stiffness from a CSV file at 50-500 Hz,
  interpolated linearly onto a 1-4 kHz grid (what a demonstration log gives), d affine in k
  (a CSV column) or by ratio.

Every problem is valid input (the loader accepts it).
"""

from __future__ import annotations

from pathlib import Path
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


def _continuous_axis(rng, duration, csv_path, column) -> Tuple[Dict, np.ndarray, np.ndarray]:
    """A smooth stiffness (sinusoid, or a few cosine modes clipped into [lo, hi]) and damping (affine
    in k, or by ratio), written at a CSV rate of 50-500 Hz and read back with linear interpolation
    onto the controller grid (what a demonstration log gives)."""
    csv_rate = float(rng.choice([50.0, 100.0, 200.0, 500.0]))
    t = np.arange(int(np.ceil(duration * csv_rate - 1e-9)) + 1) / csv_rate  # covers [0, duration]
    lo, hi = float(rng.uniform(5, 50)), float(rng.uniform(100, 600))
    if rng.random() < 0.5:
        period = float(rng.uniform(1.0, 4.0))
        k = lo + (hi - lo) * 0.5 * (1 - np.cos(2 * np.pi * t / period))
    else:
        k = np.full_like(t, 0.5 * (lo + hi))
        for _ in range(4):
            f = float(rng.uniform(0.1, 1.5))
            k += 0.25 * (hi - lo) * float(rng.uniform(-1, 1)) * np.cos(2 * np.pi * f * t + float(rng.uniform(0, 6)))
        k = np.clip(k, lo, hi)
    ax: Dict = {"mass": round(float(rng.uniform(1, 10)), 3),
                "stiffness": {"csv": str(csv_path), "column": f"k_{column}", "interpolation": "linear"}}
    if rng.random() < 0.5:
        a, sl = float(rng.uniform(1, 10)), float(rng.uniform(0.01, 0.2))
        d = a + sl * k
        ax["damping"] = {"csv": str(csv_path), "column": f"d_{column}", "interpolation": "linear"}
    else:
        d = np.full_like(k, np.nan)
        ax["damping_ratio"] = round(float(rng.uniform(0.1, 1.0)), 3)
    return ax, t, np.vstack([k, d])


def _write_csv(path: Path, t: np.ndarray, cols: Dict[str, np.ndarray]) -> None:
    names = ["t"] + list(cols)
    rows = np.column_stack([t] + [cols[c] for c in cols])
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for r in rows:
            fh.write(",".join(repr(float(v)) for v in r) + "\n")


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


def suite(csv_dir: str | Path, seed: int = 9, count: int = 200) -> List[Tuple[str, Dict]]:
    """``count`` (label, problem dict) pairs (see module docstring); the CSV files of the
    continuous problems are written into ``csv_dir`` (their paths in the dicts are absolute)."""
    rng = np.random.default_rng(seed)
    csv_dir = Path(csv_dir)
    csv_dir.mkdir(parents=True, exist_ok=True)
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
            path = csv_dir / f"{name}.csv"
            axes, cols, t = {}, {}, None
            for a in AXES[: int(rng.integers(1, 3))]:
                axes[a], t_a, kd = _continuous_axis(rng, duration, path, a)
                if t is None or len(t_a) < len(t):
                    t = t_a
                cols[f"k_{a}"], cols[f"d_{a}"] = kd[0], kd[1]
            n = len(t)
            _write_csv(path, t, {c: np.nan_to_num(v[:n], nan=0.0) for c, v in cols.items()})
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


# ------------------------------------------------------------------ running the suite
MODES = ("v4", "v2", "v3", "v4-free")


def run_one(data: Dict, mode: str) -> Dict:
    """Design one problem in one mode ("v4", "v2", "v3", "v4-free") and judge it independently:
    the checker's certificate (what ``vicopt check`` computes; V2 with the design's alpha)
    and ISE against the online filter whose output is a feasible point of the design."""
    import time

    from vicopt.conditions import check
    from vicopt.designer import design, resolve
    from vicopt.errors import InputError
    from vicopt.filters import filter_problem
    from vicopt.metrics import ise
    from vicopt.problem import problem_from_dict
    from vicopt.profile import Profile

    storage = mode.split("-")[0]
    problem = problem_from_dict(data)
    rec: Dict = {"name": data["name"], "mode": mode, "samples": samples(data), "axes": len(data["axes"])}
    opts = resolve(problem, {"storage": storage, "damping": "free" if mode.endswith("free") else "coupled"})
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = design(problem, opts)
    except InputError as exc:  # e.g. V3 with a zero desired damping: not a valid V3 problem
        rec.update(valid=False, error=str(exc), wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0)
        return rec
    rec["wall_s"] = time.perf_counter() - t0
    rec["cpu_s"] = time.process_time() - c0  # this process's CPU time: the machine is shared
    desired = problem.desired_profile()
    filt = filter_problem(problem, "v2" if storage == "v2" else "v4-smooth")
    cert = check(res.profile, storage, alpha=res.alpha)  # V2: the design's alpha (what solve reports)
    rec.update(valid=True, success=bool(res.success), status=res.status.value, kkt=res.kkt_error,
               holds=cert.holds, ise=res.ise, ise_filter=ise(filt, desired), detail=res.detail[:300])
    rec["no_worse"] = rec["ise"] <= rec["ise_filter"]
    if storage == "v2":  # the sampled-data check the V2 design's per-period conditions aim at
        from vicopt.sampled import check_sampled
        rec["sampled_holds"] = check_sampled(res.profile, "v2", alpha=res.alpha).holds
        rec["filter_sampled_holds"] = check_sampled(filt, "v2").holds  # filter (19), its own alpha
    # "never worse" per axis, against the filter's output where it is a feasible point of the
    # design: where it holds the design's certificate (V2: with the design's alpha, which is
    # SAMPLED_ALPHA below the alpha filter (19) runs with, so filter (19)'s output can fail it)
    t = problem.times()
    floors = {}
    for n in problem.axis_names:
        fax = Profile(t=t, axes={n: filt.axes[n]})
        if check(fax, storage, alpha=res.alpha).holds:
            des = Profile(t=t, axes={n: desired.axes[n]})
            floors[n] = ise(Profile(t=t, axes={n: res.profile.axes[n]}), des) <= ise(fax, des)
    rec["filter_infeasible_axes"] = [n for n in problem.axis_names if n not in floors]
    if storage in ("v4", "v3"):  # the held-profile certificate where the design plans for it (docs/sampled.md)
        from vicopt.designer.certify import held_applies
        from vicopt.sampled import HELD_CERTIFICATE, check_sampled

        applies = [n for n in problem.axis_names if held_applies(t, desired.axes[n], res.profile.axes[n])]
        rec["held_axes"] = len(applies)
        rec["held_fails"] = [n for n in applies if not check_sampled(
            Profile(t=t, axes={n: res.profile.axes[n]}), HELD_CERTIFICATE[storage]).holds]
    rec["no_worse_feasible"] = all(floors.values())
    rec["ok"] = rec["success"] and rec["holds"] and rec["no_worse_feasible"]
    return rec


def summarise(records: List[Dict]) -> List[str]:
    """Lines: per mode, success counts (certified and never worse), statuses, times."""
    out = []
    by = {m: [r for r in records if r["mode"] == m] for m in MODES}
    for m, rs in by.items():
        if not rs:
            continue
        valid = [r for r in rs if r.get("valid")]
        ok = sum(r["ok"] for r in valid)
        below = sum(r["no_worse"] for r in valid)
        infeasible = sum(bool(r["filter_infeasible_axes"]) for r in valid)
        st: Dict[str, int] = {}
        for r in valid:
            st[r["status"]] = st.get(r["status"], 0) + 1
        w = np.array([r["wall_s"] for r in valid]) if valid else np.zeros(1)
        c = np.array([r.get("cpu_s", np.nan) for r in valid]) if valid else np.zeros(1)
        out.append(f"{m:8s}: {ok}/{len(valid)} certified and never worse than the filter where its output is "
                   f"a feasible point ({below}/{len(valid)} ISE <= filter's; on {infeasible} the filter's output "
                   f"fails the design's certificate on some axis; {len(rs) - len(valid)} not valid for {m}); statuses "
                   + ", ".join(f"{k} {v}" for k, v in sorted(st.items()))
                   + f"; wall p50 {np.median(w):.2f} s, p95 {np.percentile(w, 95):.2f} s, max {w.max():.2f} s"
                   + f"; CPU p50 {np.median(c):.2f} s, p95 {np.percentile(c, 95):.2f} s, max {c.max():.2f} s")
        if any("sampled_holds" in r for r in valid):
            out.append(f"{'':10s}sampled V2 check (docs/sampled.md) holds: design "
                       f"{sum(r['sampled_holds'] for r in valid)}/{len(valid)} (design's alpha), filter (19) "
                       f"{sum(r['filter_sampled_holds'] for r in valid)}"
                       f"/{len(valid)} (its own alpha)")
        slow = sorted(valid, key=lambda r: -r["wall_s"])[:5]
        out.append(f"{'':10s}slowest: " + ", ".join(
            f"{r['name']} {r['wall_s']:.1f} s ({r.get('cpu_s', np.nan):.1f} s CPU, {r['status']})" for r in slow))
        slow = sorted(valid, key=lambda r: -r.get("cpu_s", np.nan))[:5]
        out.append(f"{'':10s}slowest CPU: " + ", ".join(
            f"{r['name']} {r.get('cpu_s', np.nan):.1f} s ({r['status']})" for r in slow))
        held = [r for r in valid if "held_axes" in r]
        if held:
            axes_ = sum(r["held_axes"] for r in held)
            fails = [r["name"] for r in held if r["held_fails"]]
            which = "the held V3 storage with its own b" if m == "v3" else "v3-held"
            out.append(f"{'':10s}{which} holds on {axes_ - sum(len(r['held_fails']) for r in held)}/{axes_} axes "
                       f"where the design plans for it (problems with a failing axis: {', '.join(fails) or 'none'})")
        bad = [r["name"] for r in valid if not r["ok"]]
        if bad:
            out.append(f"{'':10s}not ok: " + ", ".join(bad[:20]))
    for key, label in (("wall_s", "wall"), ("cpu_s", "CPU")):
        v4 = {r["name"]: r.get(key, np.nan) for r in by["v4"] if r.get("valid")}
        v3 = {r["name"]: r.get(key, np.nan) for r in by["v3"] if r.get("valid")}
        common = [n for n in v3 if n in v4]
        if common:
            ratio = np.array([v3[n] / v4[n] for n in common])
            out.append(f"V3 / V4 {label} time of the same problem: median {np.median(ratio):.2f}, p95 "
                       f"{np.percentile(ratio, 95):.2f}, max {ratio.max():.2f}, over 3x on {int(np.sum(ratio > 3))} "
                       f"of {len(common)}")
    return out
