"""Simulation runs as a library call: what ``vicopt simulate`` does, minus the files.

:func:`simulate_problem` chooses the methods, the trigger (depth or time) and the storage,
builds the scenario, runs every method on one :class:`~vicopt.sim.run.Simulator` (one compiled
step shared by all runs) and summarises each run (:func:`vicopt.sim.report.summarize`). The CLI
(:mod:`vicopt.cli.simulate`) only parses, calls this, and writes the report and plots; the sweep
runner (:mod:`vicopt.sweep.tasks`) keeps the scalar figures of ``outcome.report``.

Methods: ``raw`` (desired profile), ``v2``, ``v4``, ``v4-smooth`` (the filters; in the loop when
depth-triggered, over the scheduled profile when time-triggered), ``tank`` (the energy-tank
baseline of :mod:`vicopt.baselines.tank`, always in the loop because it is state-dependent; tank settings
from ``simulation.tank``), ``offline`` (the designer, imported lazily and only for this method;
always time-scheduled) and ``all`` (each of them; ``offline`` is listed under ``skipped`` when
the designer is not available).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, List, Optional

from ..errors import InputError, SolveError
from ..problem import Problem
from ..profile import Profile
from ..simspec import SimulationSpec, TankSpec

#: Methods of ``--method`` (``all`` runs the others).
METHODS = ("raw", "v2", "v4", "v4-smooth", "tank", "offline", "all")
#: What ``all`` runs, in table order.
ALL_METHODS = ("raw", "v2", "v4", "v4-smooth", "tank", "offline")


@dataclass
class SimulationOutcome:
    """The runs of one :func:`simulate_problem` call.

    Attributes
    ----------
    runs : dict of str to SimResult
        By label (the method, or ``csv`` for a given profile), in run order.
    rows : list of dict
        :func:`~vicopt.sim.report.summarize` of each run, same order.
    report : dict
        What ``report.json`` holds: one run's figures, or with several runs the default
        method's figures at the top level plus ``methods``, ``table`` and ``default_method``.
    skipped : dict of str to str
        Methods not run, with the reason.
    scenario : Scenario
    simulator : Simulator
        Reusable for further runs of the same scenario (its compiled steps are kept).
    storage : str
        Storage function of the balances.
    """

    runs: Dict[str, object]
    rows: List[Dict[str, object]]
    report: Dict[str, object]
    skipped: Dict[str, str]
    scenario: object
    simulator: object
    storage: str
    designer_info: Dict[str, object] = field(default_factory=dict)


def tank_params(spec: Optional[TankSpec]):
    """:class:`vicopt.baselines.tank.TankParams` of a ``simulation.tank`` section (defaults when absent)."""
    from ..baselines.tank import TankParams

    t = spec or TankSpec()
    return TankParams(initial_energy=t.initial_energy_j, threshold=t.threshold_j, max_energy=t.max_energy_j,
                      hard_cap=t.hard_cap)


def _offline_profile(problem: Problem, storage: str):
    """The offline designer's profile, imported lazily: (profile or None, reason, info)."""
    try:
        from ..designer import design, resolve  # lazy: vicopt.sim never imports the designer at import time
    except ImportError as exc:
        return None, f"the offline designer is not available ({exc})", {}
    opts = resolve(problem, {"storage": storage if storage in ("v2", "v4") else "v4"})
    res = design(problem, opts)
    info = {"designer_storage": opts.storage, "designer_success": bool(res.success),
            "designer_certificate_holds": bool(res.certificate.holds)}
    return res.profile, "", info


def simulate_problem(problem: Problem, method: Optional[str] = None, trigger: Optional[str] = None,
                     storage: Optional[str] = None, substeps: Optional[int] = None,
                     profile: Optional[Profile] = None, simulator=None,
                     hold: Optional[str] = None) -> SimulationOutcome:
    """Run one or all methods of a problem in closed loop on the simulated iiwa 14.

    Parameters
    ----------
    problem : Problem
        With x, y, z axes; ``robot``, ``environment``, ``trajectory``, ``simulation`` sections
        optional.
    method : str, optional
        One of :data:`METHODS`; default ``simulation.method``, else ``v4-smooth``. Ignored when
        ``profile`` is given.
    trigger : {"depth", "time"}, optional
        Desired level from the needle's layer or from the problem's axes; default
        ``simulation.trigger`` for needle problems, else ``time``.
    storage : {"v1", "v2", "v4"}, optional
        Storage of the balance; default ``simulation.storage``, else ``v4``.
    substeps : int, optional
        Integration sub-steps per control period (1..64); default ``simulation.substeps``.
    profile : Profile, optional
        A profile on the problem grid, run time-scheduled under the label ``csv``.
    simulator : Simulator, optional
        Reuse the compiled steps of an earlier call on the same problem.
    hold : {"torque", "impedance"}, optional
        What the controller holds over a control period (:data:`vicopt.sim.robot.HOLDS`): the
        joint torque of t_n (a real sampled-data controller), or only the impedance (k_n, d_n)
        with the law re-evaluated at every integration sub-step (the model the sampled
        certificate covers). Default ``simulation.hold``, else ``torque``.

    Returns
    -------
    SimulationOutcome

    Raises
    ------
    InputError
        Bad option or problem (field named); ``offline`` asked alone without a designer.
    SolveError
        A run that diverged (non-finite state).
    """
    from ..filters import filter_problem
    from .report import summarize, table
    from .robot import HOLDS
    from .run import Simulator
    from .scenario import build_scenario

    if method is not None and method not in METHODS:
        raise InputError("--method", method, f"must be one of {', '.join(METHODS)}")
    if trigger is not None and trigger not in ("depth", "time"):
        raise InputError("--trigger", trigger, "must be depth or time")
    if storage is not None and storage not in ("v1", "v2", "v4"):
        raise InputError("--storage", storage, "must be v1, v2 or v4")
    if substeps is not None and not 1 <= substeps <= 64:
        raise InputError("--substeps", substeps, "must be between 1 and 64")
    if hold is not None and hold not in HOLDS:
        raise InputError("--hold", hold, f"must be one of {', '.join(HOLDS)}")
    sim_spec = problem.simulation or SimulationSpec()
    storage = storage or sim_spec.storage
    hold = hold or sim_spec.hold
    if simulator is not None:
        scenario = simulator.scenario
        if scenario.problem is not problem:
            raise InputError("simulator", scenario.problem.name, "was built for another problem")
    else:
        scenario = build_scenario(problem, substeps=substeps)
    needle = scenario.env.type == "needle"
    if trigger == "depth" and not needle:
        raise InputError("--trigger", "depth", "needs a needle environment (environment.type: needle)")
    if trigger is None:
        trigger = sim_spec.trigger if needle else "time"

    jobs = []  # (label, kind, payload)
    designer_info: Dict[str, object] = {}
    skipped: Dict[str, str] = {}
    chosen = method or sim_spec.method
    if profile is not None:
        jobs.append(("csv", "profile", profile))
    else:
        methods = list(ALL_METHODS) if chosen == "all" else [chosen]
        for m in methods:
            if m == "offline":
                prof, why, info = _offline_profile(problem, storage)
                designer_info.update(info)
                if prof is None:
                    if chosen == "all":
                        skipped["offline"] = why
                        continue
                    raise InputError("--method", "offline", why)
                jobs.append(("offline", "profile", prof))
            elif m == "tank":
                jobs.append(("tank", "tank", trigger))
            elif trigger == "depth":
                jobs.append((m, "depth", m))
            else:
                jobs.append((m, "profile", problem.desired_profile() if m == "raw" else filter_problem(problem, m)))

    simulator = simulator or Simulator(scenario)
    S = substeps
    runs, rows = {}, []
    for label, kind, payload in jobs:
        if kind == "depth":
            res = simulator.run_depth_triggered(payload, substeps=S, hold=hold)
        elif kind == "tank":
            res = simulator.run_tank(tank_params(sim_spec.tank), trigger=payload, substeps=S, hold=hold)
        else:
            res = simulator.run_profile(payload, label, substeps=S, hold=hold)
        summary = summarize(res, scenario, storage)
        if label == "offline":
            summary.update(designer_info)
        if not summary["finite"]:
            raise SolveError(f"the simulation of {label} diverged (non-finite state)")
        runs[label] = res
        rows.append(summary)

    if len(rows) == 1:
        report = dict(rows[0])
    else:
        # top level: the figures of the problem's default method; every method under "methods"
        main_row = next((r for r in rows if r["method"] == sim_spec.method), rows[0])
        report = dict(main_row)
        report["default_method"] = main_row["method"]
        report["methods"] = {r["method"]: r for r in rows}
        report["table"] = table(rows).splitlines()
    report.update({"problem": problem.name, "setup_time_s": simulator.setup_time_s, "skipped": skipped,
                   "integrator": f"semi-implicit Euler, {S or scenario.sim.substeps} sub-steps per period, "
                                 + ("ZOH torque" if hold == "torque" else "held impedance (law at every sub-step)")})
    return SimulationOutcome(runs=runs, rows=rows, report=report, skipped=skipped, scenario=scenario,
                             simulator=simulator, storage=storage, designer_info=designer_info)
