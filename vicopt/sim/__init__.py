"""Closed-loop simulation of a VIC profile on a Pinocchio KUKA iiwa 14 (issue 4).

Modules, one idea each:

- :mod:`.config`: the optional problem-file sections ``robot``, ``environment``, ``trajectory``,
  ``simulation`` (pydantic, validated on load with the rest of the problem);
- :mod:`.dynamics`: rigid-body dynamics of the serial chain as CasADi expressions, built from the
  Pinocchio model (checked against Pinocchio's own RNEA/CRBA/Jacobians in the tests);
- :mod:`.tissue`: the needle-insertion phantom (Okamura et al. 2004 style) and the spring-damper wall;
- :mod:`.controller`: task-space impedance (2) by computed torque with the measured wrench;
- :mod:`.robot`: the Pinocchio model, inverse kinematics of the start pose, and the closed-loop
  step (controller + sub-stepped dynamics) as one CasADi Function;
- :mod:`.compiled`: that Function generated as C, compiled (gcc, cached) and called through
  ctypes, per control period or in chunks;
- :mod:`.scenario`: a problem turned into arrays (reference, schedule, parameters, initial state);
- :mod:`.run`: the 500 Hz loops (time-scheduled profile in compiled chunks, or an online filter in
  the loop, depth-triggered);
- :mod:`.report`: storage balance and the figures of a run (plots and ``report.json`` are
  drawn by :mod:`vicopt.reports.simulation`);
- :mod:`.session`: :func:`simulate_problem`, the library form of ``vicopt simulate`` (methods,
  trigger, runs, summaries; no files).

Importing this package imports nothing heavy; Pinocchio and CasADi are imported by the modules
that need them.
"""

__all__ = ["METHODS", "SimulationOutcome", "simulate_problem"]


def __getattr__(name):
    # lazy (PEP 562): importing the package stays cheap (session pulls in the problem model,
    # the filters and the dynamics)
    if name in __all__:
        from . import session

        return getattr(session, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
