"""Resource figures of the input limits (issue 12, defect 9): memory of reading a large profile
CSV against its size, time and error-line length of refusing YAML alias bombs.

    PYTHONPATH=. python benchmarks/hostile_limits.py [--samples 2000000]

Each figure is measured in a fresh process (peak RSS from getrusage).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

READ = """
import resource, sys, time
from vicopt.problem import load_problem
from vicopt.profile_io import read_profile_csv
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
p = load_problem(sys.argv[1])
t0 = time.perf_counter()
prof = read_profile_csv(sys.argv[2], p)
wall = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(base, peak, wall, prof.axes["x"].k.nbytes)
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=2_000_000)
    args = ap.parse_args()
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        n = args.samples - 1
        prob = tmp / "p.yaml"
        prob.write_text(f"name: big\nrate_hz: 1000\nduration_s: {n / 1000!r}\nbeta: 10\naxes:\n  x:\n    mass: 2\n"
                        "    stiffness: [[0, 5], [1, 50]]\n    damping_ratio: 0.5\n")
        csv = tmp / "p.csv"
        subprocess.run([sys.executable, "-m", "vicopt", "filter", str(prob), "--storage", "v2", "-o", str(csv),
                        "--max-samples", str(args.samples)], env=env, check=True, capture_output=True)
        size = csv.stat().st_size
        r = subprocess.run([sys.executable, "-c", READ, str(prob), str(csv)], env={**env, "VICOPT_MAX_SAMPLES":
                           str(args.samples)}, capture_output=True, text=True, check=True)
        base, peak, wall, kbytes = r.stdout.split()
        rise = (int(peak) - int(base)) * 1024
        print(f"profile CSV of {args.samples:,} samples, 4 columns: {size / 2**20:.0f} MiB on disk; reading it "
              f"raises peak RSS by {rise / 2**20:.0f} MiB ({rise / size:.2f} x the file, data kept "
              f"{4 * int(kbytes) / 2**20:.0f} MiB), {float(wall):.1f} s")
        for levels, width in ((9, 9), (6, 30)):
            lines = ["anchors:", "  a0: &a0 [0, 1]"] + [
                f"  a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * width) + "]" for i in range(1, levels + 1)]
            bomb = tmp / "bomb.yaml"
            bomb.write_text("\n".join(lines) + f"\nname: b\nrate_hz: 100\nduration_s: 1\nbeta: 1\naxes:\n  x:\n"
                            f"    mass: 1\n    stiffness: *a{levels}\n    damping_ratio: 1\n")
            t0 = time.perf_counter()
            r = subprocess.run([sys.executable, "-m", "vicopt", "filter", str(bomb), "--storage", "v4", "-o",
                                str(tmp / "o.csv")], env=env, capture_output=True, text=True)
            wall = time.perf_counter() - t0
            print(f"alias bomb of {bomb.stat().st_size} bytes ({width}^{levels} = {width ** levels:.3g} leaves): "
                  f"exit {r.returncode} in {wall:.2f} s (process included), error line {len(r.stderr)} characters")
    print(json.dumps({"note": "rerun: PYTHONPATH=. python benchmarks/hostile_limits.py"}))


if __name__ == "__main__":
    main()
