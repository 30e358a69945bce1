"""``vicopt demo PROBLEM.yaml -o OUTDIR``: the three online filters side by side."""

from __future__ import annotations

from pathlib import Path

from ._vocabulary import add_output, add_problem

NAME = "demo"
HELP = "run the three online filters on a problem; write profiles, a report and Fig. 1-style plots"
ORDER = 90
WRITES = {"output": ["v2.csv", "v4.csv", "v4-smooth.csv", "fig1_gamma.png", "stiffness_damping.png", "report.md"]}


def add_arguments(p) -> None:
    add_problem(p)
    add_output(p, "directory", "output directory")


def run(args) -> int:
    from ..atomic import OutputError, OutputSet
    from ..conditions import check
    from ..filters import METHODS, filter_problem
    from ..analysis.lti import levels_report
    from ..metrics import MAX_LISTED, ise, step_time_summary, step_times
    from ..reports.plots import plot_gamma, plot_stiffness
    from ..problem import load_problem
    from ..profile_io import profile_to_csv_text

    problem = load_problem(args.problem)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise OutputError("-o", str(out), "exists and is not a directory")
    desired = problem.desired_profile()
    profiles = {m: filter_problem(problem, m) for m in METHODS}
    lines = [f"# Online filters on `{problem.name}`", "",
             f"{problem.rate_hz:g} Hz, {problem.duration_s:g} s, beta = {problem.beta:g} 1/s, "
             f"alpha (V2) = {problem.alpha():.6g} 1/s.", "",
             "| filter | ISE [s] | time to 90 % of each step [s] | V2 check | V4 check (min relative (30)) |",
             "|---|---|---|---|---|"]
    for m, prof in profiles.items():
        steps = step_times(prof, desired)
        if len(steps) <= MAX_LISTED:
            times = ", ".join(f"{s.axis} {s.k_from:g}->{s.k_to:g}: {s.time:.3f}" for s in steps)
        else:  # a continuous profile: a switch at nearly every sample
            times = step_time_summary(steps)["text"]
        c2, c4 = check(prof, "v2"), check(prof, "v4")
        r30 = c4.min_relative()["(30)"]
        lines.append(f"| {m} | {ise(prof, desired):.4f} | {times} | {'holds' if c2.holds else 'fails'} | "
                     f"{'holds' if c4.holds else 'fails'} ({r30:.3g}) |")
    first = problem.axis_names[0]
    labels = {m: f"{m}: {METHODS[m].split(',')[0]}" for m in profiles}
    with OutputSet(inputs=[args.problem]) as staged:  # every file or none
        for m, prof in profiles.items():
            staged.write_text(out / f"{m}.csv", profile_to_csv_text(prof))
        plot_gamma({labels[m]: p for m, p in profiles.items()}, desired, first, staged.file(out / "fig1_gamma.png"),
                   title=f"{problem.name}: gamma of each filter against gammabar (paper Fig. 1)")
        plot_stiffness(profiles, desired, staged.file(out / "stiffness_damping.png"))
        lines += ["", "Each level on its own is an LTI mass-spring-damper; what the filters guard against is the "
                  "variation between them:", "", levels_report(problem)]
        report = "\n".join(lines) + "\n"
        staged.write_text(out / "report.md", report)
    print(report)
    print(f"wrote {out}/: {', '.join(f'{m}.csv' for m in profiles)}, fig1_gamma.png, stiffness_damping.png, report.md")
    return 0
