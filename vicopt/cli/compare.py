"""``vicopt compare PROBLEM.yaml -o OUTDIR``: desired profile, online filters and offline designs
side by side (the table is :func:`vicopt.reports.compare.compare_problem`).

Written to OUTDIR: ``compare.md``, ``compare.csv``, ``stiffness.png`` (k(t), d(t)),
``margins.png`` (relative margins of (30) and (13) over time) and the offline profiles
(``offline_v4.csv``, ``offline_v3.csv``). The 1-D loop and the tank follow the problem's
``loop1d`` section (README, "The 1-D closed loop of compare"); ``--tank-energy`` and
``--tank-threshold`` override its T(0) and epsilon.
"""

from __future__ import annotations

from pathlib import Path

from ._vocabulary import add_output, add_problem

NAME = "compare"
HELP = "compare the desired profile, the online filters and the offline designs (table and plots)"
ORDER = 35
WRITES = {"output": ["compare.md", "compare.csv", "offline_v4.csv", "offline_v3.csv", "stiffness.png",
                     "margins.png"]}


def add_arguments(p) -> None:
    add_problem(p)
    add_output(p, "directory", "output directory")
    p.add_argument("--no-v3", action="store_true", help="skip the offline V3 design")
    p.add_argument("--tank-energy", type=float, default=None,
                   help="tank baseline: initial energy T(0) [J] "
                   "(default: the file's loop1d.tank.initial_energy_j, else 1)")
    p.add_argument("--tank-threshold", type=float, default=None,
                   help="tank baseline: energy below which the variation is blocked [J] "
                   "(default: the file's loop1d.tank.threshold_j, else 0.01)")


def run(args) -> int:
    from ..atomic import OutputError, OutputSet
    from ..errors import InputError
    from ..problem import load_problem
    from ..profile_io import profile_to_csv_text
    from ..reports.compare import compare_problem, csv_text, plot_margins, tank_settings
    from ..reports.plots import plot_stiffness

    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise OutputError("-o", str(out), "exists and is not a directory")
    problem = load_problem(args.problem)
    try:
        tank_params = tank_settings(problem, args.tank_energy, args.tank_threshold)
    except InputError as exc:  # the file's tank is valid: a flag is out of range or does not fit it
        flag = "--tank-energy" if exc.field == "tank.initial_energy" else "--tank-threshold"
        raise InputError(flag, exc.value, exc.reason.replace("tank.", "loop1d.tank.")) from None
    result = compare_problem(problem, include_v3=not args.no_v3, tank_params=tank_params)
    desired = result.profiles["desired (raw)"]
    shown = {k: v for k, v in result.profiles.items() if k != "desired (raw)"}
    with OutputSet(inputs=[args.problem]) as staged:  # every file or none
        staged.write_text(out / "compare.md", result.markdown)
        staged.write_text(out / "compare.csv", csv_text(result.rows))
        for storage, prof in result.offline.items():
            staged.write_text(out / f"offline_{storage}.csv", profile_to_csv_text(prof))
        plot_stiffness(shown, desired, staged.file(out / "stiffness.png"))
        plot_margins(shown, staged.file(out / "margins.png"))
    print(result.markdown, end="")
    print(f"wrote {out}/compare.md, compare.csv, stiffness.png, margins.png, "
          + ", ".join(f"offline_{s}.csv" for s in result.offline))
    return 0
