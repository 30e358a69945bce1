"""``vicopt audit LOG -o OUTDIR``: was a recorded run passive? (:mod:`vicopt.audit`)

LOG is a CSV log (columns ``t`` and per axis ``e_A, edot_A, f_A, k_A, d_A, m_A``) or a rosbag2
directory (sqlite3 or mcap) of ``cartesian_control_msgs/msg/VicControllerState``, as
cartesian_vic_controller publishes on ``~/status``. Writes ``report.json``, ``report.md``,
``balance.png`` and ``impedance.png`` (all or nothing). Exit status: 0 the storage balance
holds within the tolerance, 1 it does not, 2 bad input. Conventions: docs/audit.md.
"""

from __future__ import annotations

from pathlib import Path

from ._vocabulary import add_output

NAME = "audit"
HELP = "passivity of a recorded run (CSV log or VicControllerState rosbag2): storage balance per axis"
ORDER = 45
WRITES = {"output": ["report.json", "report.md", "balance.png", "impedance.png"]}


def add_arguments(p) -> None:
    p.add_argument("log", help="CSV log, or rosbag2 directory (sqlite3 or mcap)")
    add_output(p, "directory", "output directory (new, empty, or an earlier audit's)")
    p.add_argument("--storage", default="v4", choices=("v1", "v2", "v4", "all"),
                   help="storage function of the balance (default v4, as simulate); 'all': passive when one holds")
    p.add_argument("--topic", help="bag topic (default: the only VicControllerState topic)")
    p.add_argument("--axes", help="comma-separated axes among x,y,z,rx,ry,rz (default x,y,z)")
    p.add_argument("--alpha", type=float, help="alpha of V2 [1/s] (default: min d / max m over the log)")
    p.add_argument("--rtol", type=float, help="balance tolerance relative to max V (default 1e-4, as simulate)")
    p.add_argument("--gap-factor", type=float, help="an interval longer than this many nominal periods is a gap "
                                                   "(default 1.5)")
    p.add_argument("--period", type=float, help="nominal control period [s] (default: median of the first intervals)")


def run(args) -> int:
    from ..audit import run_audit
    from ..audit.clean import DEFAULT_GAP_FACTOR
    from ..audit.report import check_outdir, write_outputs
    from ..storage import BALANCE_RTOL

    out, log = Path(args.output), Path(args.log)
    check_outdir(out, log)
    outcome = run_audit(log, storage=args.storage, axes=args.axes, topic=args.topic, alpha=args.alpha,
                        rtol=BALANCE_RTOL if args.rtol is None else args.rtol,
                        gap_factor=DEFAULT_GAP_FACTOR if args.gap_factor is None else args.gap_factor,
                        period_s=args.period)
    write_outputs(outcome, out, log)
    rep = outcome.report
    for line in rep["findings"]:
        print(f"note: {line}")
    for s, res in rep["balance"].items():
        tot = res["total"]
        print(f"{s.upper()}: balance min {tot['storage_balance_min']:.4g} J at "
              f"t = {tot['storage_balance_min_t_s']:.6g} s,"
              f" worst fall {tot['worst_fall_j']:.4g} J ({tot['worst_fall_relative']:.3g} of V_max "
              f"{tot['storage_max']:.4g} J), {tot['intervals_count']} interval(s) beyond tolerance: "
              f"{'holds' if tot['holds'] else 'DOES NOT HOLD'}")
    v = rep["verdict"]
    print(f"{'passive' if v['passive'] else 'not passive'} along the recorded run; wrote {out / 'report.json'}")
    return outcome.exit_code
