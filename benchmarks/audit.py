"""Speed and memory of ``vicopt audit`` on a long controller log, and the full-needle round trip.

    python benchmarks/audit.py                  # 10 min at 500 Hz = 300,000 messages, sqlite3
    python benchmarks/audit.py --storage mcap   # the same bag in mcap
    python benchmarks/audit.py --minutes 1      # a shorter log (memory comparison)
    python benchmarks/audit.py --needle         # also: problems/needle_insertion.yaml, every method,
                                                # simulate --bag then audit, relative differences

The bag is generated here (an exact 3-axis impedance trajectory, f = m edd + d edot + k e, the
stiffness switching between levels every 20 s, rendered and desired matrices filled) in batches
with vicopt.export.vicstate.write_state_batches, so the generator never holds the log either.
The audit runs as ``vicopt audit BAG -o OUT`` in a child process: its wall time (everything:
reading, decoding, the balance, the checker, report and plots) and its peak resident memory
(getrusage of the child) are printed. Target: <= 10 s for 300,000 messages, memory not growing
with the log length.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vicopt.export.vicstate import BATCH, write_state_batches  # noqa: E402


def batches(n: int, rate: float):
    """Rows of an exact impedance trajectory on x, y, z, BATCH samples at a time."""
    dt = 1.0 / rate
    m = np.array([5.0, 5.0, 8.0])
    amp = np.array([0.004, 0.003, 0.006])
    w1 = np.array([2.1, 3.3, 1.7])
    w2 = np.array([9.0, 11.0, 7.5])
    levels = np.array([500.0, 1500.0, 3000.0, 800.0])
    start = 1_700_000_000 * 10**9
    for a in range(0, n, BATCH):
        idx = np.arange(a, min(a + BATCH, n))
        t = idx * dt
        tt = t[:, None]
        e = amp * (np.sin(w1 * tt) + 0.3 * np.sin(w2 * tt))
        ed = amp * (w1 * np.cos(w1 * tt) + 0.3 * w2 * np.cos(w2 * tt))
        edd = amp * (-w1**2 * np.sin(w1 * tt) - 0.3 * w2**2 * np.sin(w2 * tt))
        k = np.tile(levels[(t // 20.0).astype(int) % len(levels)][:, None], (1, 3))
        d = 2 * 0.7 * np.sqrt(k * m)
        f = m * edd + d * ed + k * e
        nb = len(idx)
        p = np.column_stack([0.5 + 0.001 * np.sin(0.1 * t), np.zeros(nb), 0.3 + 0.0 * t])
        v = np.column_stack([0.0001 * np.cos(0.1 * t), np.zeros(nb), np.zeros(nb)])
        quat = np.tile([0.0, 1.0, 0.0, 0.0], (nb, 1))
        z3 = np.zeros((nb, 3))

        def mats(diag3, rot, nb=nb):
            M = np.zeros((nb, 36))
            M[:, [0, 7, 14]] = diag3
            M[:, [21, 28, 35]] = rot
            return M

        Mm = mats(np.tile(m, (nb, 1)), 0.1)
        Dm = mats(d, 0.9)
        Km = mats(k, 10.0)
        rows = {"desired_pose": np.column_stack([p + e, quat]), "desired_velocity": np.column_stack([v + ed, z3]),
                "desired_acceleration": np.zeros((nb, 6)), "desired_inertia": Mm, "desired_damping": Dm,
                "desired_stiffness": Km, "pose": np.column_stack([p, quat]), "velocity": np.column_stack([v, z3]),
                "acceleration": np.zeros((nb, 6)), "wrench": np.column_stack([-f, z3]),
                "rendered_inertia": Mm, "rendered_damping": Dm, "rendered_stiffness": Km}
        yield start + np.rint(t * 1e9).astype(np.int64), rows


def decode_speed(bag: Path) -> None:
    """Bulk CDR decoding (vicopt.export.cdr) against rosbags' per-message deserializer."""
    from vicopt.audit.sources import OPTIONAL, REQUIRED, BagSource
    from vicopt.export.cdr import BatchDecoder

    src = BagSource(bag, None)
    raws = next(src._sqlite_batches())[0] if src._sqlite_files else None
    src.close()
    if raws is None:
        return
    store = src.decoder.store
    dec = BatchDecoder(store, src.msgtype, {p: 36 for p in REQUIRED + OPTIONAL})
    t0 = time.perf_counter()
    dec.decode(raws)
    fast = (time.perf_counter() - t0) / len(raws)
    k = min(len(raws), 1000)
    t0 = time.perf_counter()
    for raw in raws[:k]:
        store.deserialize_cdr(raw, src.msgtype)
    slow = (time.perf_counter() - t0) / k
    print(f"decode: bulk {fast * 1e6:.1f} us/message ({len(raws)} at once), rosbags deserialize_cdr "
          f"{slow * 1e6:.0f} us/message ({len(raws[0])} bytes each)")


def audit_child(bag: Path, out: Path, extra=()):
    """Run ``vicopt audit`` in a child: (result, wall [s], CPU user+sys [s], peak RSS [kB])."""
    # a fresh interpreter per measurement, so that RUSAGE_CHILDREN's peak is this child's
    code = ("import resource, subprocess, sys, time\n"
            "t0 = time.perf_counter()\n"
            "r = subprocess.run(sys.argv[1:], capture_output=True, text=True)\n"
            "ru = resource.getrusage(resource.RUSAGE_CHILDREN)\n"
            "print(time.perf_counter() - t0, ru.ru_utime + ru.ru_stime, ru.ru_maxrss, r.returncode)\n"
            "sys.stderr.write(r.stderr)\n")
    r = subprocess.run([sys.executable, "-c", code, sys.executable, "-m", "vicopt", "audit", str(bag), "-o", str(out),
                        *extra], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True)
    wall, cpu, rss, code_ = r.stdout.split()
    r.returncode = int(code_)
    return r, float(wall), float(cpu), float(rss)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--storage", choices=("sqlite3", "mcap"), default="sqlite3")
    ap.add_argument("--dir", help="work directory (default: a temporary one, removed)")
    ap.add_argument("--needle", action="store_true", help="also the full needle round trip")
    args = ap.parse_args()
    work = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="vicopt-audit-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    try:
        n = int(round(args.minutes * 60 * args.rate))
        bag = work / f"bag_{n}_{args.storage}"
        if not bag.exists():
            t0 = time.perf_counter()
            write_state_batches(bag, batches(n, args.rate), storage=args.storage)
            print(f"generated {n} messages ({args.minutes:g} min at {args.rate:g} Hz, {args.storage}) in "
                  f"{time.perf_counter() - t0:.1f} s; bag {sum(p.stat().st_size for p in bag.iterdir()) / 1e6:.0f} MB")
        if args.storage == "sqlite3":
            decode_speed(bag)
        out = work / "audit_out"
        shutil.rmtree(out, ignore_errors=True)
        r, wall, cpu, rss = audit_child(bag, out)
        load = os.getloadavg()[0]
        print(f"vicopt audit {n} messages ({args.storage}): exit {r.returncode}, wall {wall:.2f} s, CPU {cpu:.2f} s "
              f"(user+sys; load average {load:.1f} on {os.cpu_count()} cores), {n / wall / 1e3:.0f} k messages/s, "
              f"peak RSS {rss / 1024:.0f} MB (target <= 10 s)")
        if r.returncode not in (0, 1):
            print(r.stderr)
            return 1
        rep = json.loads((out / "report.json").read_text())
        tot = rep["balance"]["v4"]["total"]
        print(f"  V4 total: B_min {tot['storage_balance_min']:.4g} J, worst fall {tot['worst_fall_j']:.4g} J, "
              f"{tot['intervals_count']} interval(s); checker windows {rep['checker']['windows']}")
        if args.needle:
            needle(work)
    finally:
        if not args.dir:
            shutil.rmtree(work, ignore_errors=True)
    return 0


def needle(work: Path) -> None:
    """problems/needle_insertion.yaml: simulate --method all --bag, then audit each bag."""
    sim = work / "needle"
    shutil.rmtree(sim, ignore_errors=True)
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "vicopt", "simulate", "problems/needle_insertion.yaml", "--method", "all",
                        "--bag", "-o", str(sim)], cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)},
                       capture_output=True, text=True)
    print(f"simulate needle_insertion --method all --bag: exit {r.returncode}, {time.perf_counter() - t0:.1f} s")
    if r.returncode:
        print(r.stderr)
        return
    rep = json.loads((sim / "report.json").read_text())
    for method, row in rep["methods"].items():
        out = work / f"aud_{method}"
        shutil.rmtree(out, ignore_errors=True)
        a, wall, _, _ = audit_child(sim / "bags" / method, out)
        got = json.loads((out / "report.json").read_text())["balance"]["v4"]["total"]
        ref = row["storage_balance_min"]
        print(f"  {method:10s} simulate B_min {ref: .6e}  audit {got['storage_balance_min']: .6e}  "
              f"rel diff {abs(got['storage_balance_min'] - ref) / abs(ref):.1e}  audit exit {a.returncode} "
              f"(worst fall {got['worst_fall_relative']:.2e} of V_max) {wall:.1f} s")


if __name__ == "__main__":
    sys.exit(main())
