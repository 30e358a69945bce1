"""benchmarks/v3_breakdown.py on a problem file (``--problem``) with ``--restart``: every b-free
window of the V3 design solved again from that solve's own result (the measurement of what a
better start of the b-free solve could save, docs/designer.md). Run in a subprocess: the script
wraps ``window_solve._solve_nlp`` and ``ipm.solve`` for the rest of its process.

The restart from the design's own result at the design's barrier parameter must end where the
design ended (the same objective to 1e-6 relative, feasible): the result is the interior point's
stationary point, whatever the start that reached it.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBLEM = """name: paper-6s
rate_hz: 500
duration_s: 6
beta: 10
axes:
  x:
    mass: 10
    stiffness: [[0, 2], [2.001, 22], [4.001, 2]]
    damping_ratio: 0.1
"""


def test_restart_from_the_b_free_result_ends_at_the_same_objective(tmp_path):
    path = tmp_path / "paper_6s.yaml"
    path.write_text(PROBLEM)
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "v3_breakdown.py"), "--problem", str(path),
                          "--restart", "2.8284e-3"], capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert out.returncode == 0, out.stderr
    assert re.search(r"^paper-6s \(load .*\): V4 .* V3 b-free .* s \((\d+) it\)", out.stdout, re.M), out.stdout
    rows = re.findall(r"b-free window (\d+) samples .*: design (\d+) it, (\w+), f ([0-9.e+-]+); from that result: "
                      r"mu0 0.00283 (\d+) it (\w+) f ([0-9.e+-]+)( \(last iterate infeasible\))? ", out.stdout)
    assert rows, out.stdout
    for n, _, term, f, _, term2, f2, infeasible in rows:
        assert term in ("CONVERGED", "ACCEPTABLE") and term2 in ("CONVERGED", "ACCEPTABLE"), out.stdout
        assert not infeasible, out.stdout
        assert abs(float(f2) - float(f)) <= 1e-6 * abs(float(f)), (n, f, f2)


def _design_line(stdout):
    m = re.search(r"^paper-6s \(load .*\): V4 .* V4 candidate .* \((\d+) it\), V3 b-free .* \((\d+) it\)", stdout, re.M)
    assert m, stdout
    return m.groups()


def test_front_lists_the_stages_where_the_full_step_leaves_the_feasible_set(tmp_path):
    # --front: per V3 interior-point run, the iterations at a feasible iterate whose full step
    # makes some c(x) <= 0, with the stages (within the window) and the count per constraint row;
    # the diagnostic does not change the solves (the same iterations as without it)
    path = tmp_path / "paper_6s.yaml"
    path.write_text(PROBLEM)
    runs = {}
    for flag in ([], ["--front"]):
        out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "v3_breakdown.py"), "--problem", str(path),
                              *flag], capture_output=True, text=True, cwd=ROOT, timeout=600)
        assert out.returncode == 0, out.stderr
        runs[bool(flag)] = out.stdout
    assert _design_line(runs[True]) == _design_line(runs[False]), runs
    heads = re.findall(r"^    front of the (\d+)-sample run \(mu0 ([0-9.e+-]+), (\d+) it\): (\d+) iterations",
                       runs[True], re.M)
    assert heads and any(float(mu0) < 0.1 and int(k) > 0 for _, mu0, _, k in heads), runs[True]
    lines = re.findall(r"^      it (\d+) mu \S+: full step c <= 0 on (\d+) stages \(samples (-?\d+)\.\.(-?\d+)\), "
                       r"per row \{([^}]*)\}", runs[True], re.M)
    assert len(lines) == sum(int(k) for *_, k in heads), runs[True]
    n_max = max(int(n) for n, *_ in heads)
    for _, stages, lo, hi, rows in lines:
        counts = [int(v.split(":")[1]) for v in rows.split(",")]
        assert -1 <= int(lo) <= int(hi) <= n_max and int(stages) <= int(hi) - int(lo) + 1, (lo, hi, stages)
        assert max(counts) <= int(stages) <= sum(counts), rows
