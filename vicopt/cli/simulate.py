"""``vicopt simulate PROBLEM.yaml [--profile CSV | --method M] -o OUTDIR``: closed loop on the iiwa 14.

The runs are :func:`vicopt.sim.session.simulate_problem`; this module parses the options and
writes ``OUTDIR/report.json`` (figures of :func:`vicopt.sim.report.summarize`; with
``--method all`` one entry per method and a comparison table) and the plots ``depth.png``,
``force.png``, ``stiffness.png``, ``storage_balance.png``; with ``--bag`` also ``bags/<method>/``,
each run as the controller's VicControllerState log (:mod:`vicopt.export.vicstate`, the input of
``vicopt audit``). Everything is computed first and
written through a temporary directory, so a failed run leaves no partial output.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from ._vocabulary import add_output, add_problem

NAME = "simulate"
HELP = "run a profile in closed loop on the simulated KUKA iiwa 14 (500 Hz task-space impedance)"
ORDER = 40
WRITES = {"output": ["report.json", "depth.png", "force.png", "stiffness.png", "storage_balance.png", "bags"]}

_METHODS = ("raw", "v2", "v4", "v4-smooth", "tank", "offline", "all")


def add_arguments(p) -> None:
    add_problem(p)
    src = p.add_mutually_exclusive_group()
    src.add_argument("--profile", help="profile CSV on the problem grid (time-scheduled)")
    src.add_argument("--method", choices=_METHODS,
                     help="raw desired profile, a filter (in the loop when depth-triggered), the energy-tank "
                          "baseline (in the loop), the offline designer, or all of them (default: the "
                          "problem's simulation.method, else v4-smooth)")
    p.add_argument("--trigger", choices=("depth", "time"),
                   help="desired profile from the needle's actual layer (depth) or from the problem's axes "
                        "(time); default: simulation.trigger for needle problems, else time")
    p.add_argument("--storage", choices=("v1", "v2", "v4"), help="storage of the balance (default v4)")
    p.add_argument("--substeps", type=int, help="integration sub-steps per control period (default 2)")
    p.add_argument("--hold", choices=("torque", "impedance"),
                   help="what the controller holds over a period: the joint torque of t_n (torque, a real "
                        "sampled-data controller) or only the impedance k_n, d_n, with the law evaluated again "
                        "at every sub-step (impedance, the model the sampled certificate covers); default: "
                        "simulation.hold, else torque")
    p.add_argument("--bag", action="store_true",
                   help="also write each run as OUTDIR/bags/<method>/, a rosbag2 of VicControllerState at the "
                        "control rate, as cartesian_vic_controller publishes it (input of vicopt audit)")
    p.add_argument("--bag-storage", choices=("sqlite3", "mcap"), default="sqlite3", help="storage of --bag")
    add_output(p, "directory", "output directory")


def run(args) -> int:
    from ..atomic import OutputError, OutputSet
    from ..errors import InputError
    from ..problem import load_problem
    from ..profile_io import read_profile_csv
    from ..reports.simulation import plot_runs, to_json
    from ..sim.report import table
    from ..sim.session import simulate_problem

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise OutputError("-o", str(out), "exists and is not a directory (simulate writes a directory)")
    problem = load_problem(args.problem)
    if args.substeps is not None and not 1 <= args.substeps <= 64:
        raise InputError("--substeps", args.substeps, "must be between 1 and 64")
    profile = read_profile_csv(args.profile, problem) if args.profile else None
    outcome = simulate_problem(problem, method=args.method, trigger=args.trigger, storage=args.storage,
                               substeps=args.substeps, profile=profile, hold=args.hold)

    with OutputSet(inputs=[args.problem, args.profile]) as staged:
        tmp = staged.scratch(out / "plots")  # inside OUTDIR: its parent may be read-only
        files = plot_runs(outcome.runs, outcome.scenario, outcome.storage, tmp)
        for name in files:
            shutil.move(str(tmp / name), str(staged.file(out / name)))
        staged.write_text(out / "report.json", to_json(outcome.report))
        if args.bag:  # the runs as the controller's ~/status log (vicopt.export.vicstate)
            from ..export.vicstate import write_sim_bag

            bags = staged.directory(out / "bags")
            for label, res in outcome.runs.items():
                write_sim_bag(bags / label, res, outcome.scenario, storage=args.bag_storage)
    print(table(outcome.rows))
    for label, why in outcome.skipped.items():
        print(f"{label}: skipped ({why})")
    print(f"wrote {out / 'report.json'} and {len(files)} plots")
    return 0
