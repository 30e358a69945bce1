"""V3's candidates are judged once each (``run._v3_candidates``).

Each candidate axis is checked against V3's sample certificate (``certify.axis_certificate``,
``vicopt.conditions.check``) and the held one with its own b (``certify.held_verdict``,
``vicopt.sampled.check_sampled``). The V4 candidate's b = (1 - eps) d is chosen by
``certify.v3_held_b_checked`` only where both hold, so the candidate is not checked again, and
``certify.never_worse`` does not check the chosen candidate's certificate again. Before, the V4
candidate was checked twice by both checkers and the chosen axis once more by never_worse.
"""

from __future__ import annotations

from vicopt.conditions import check
from vicopt.designer import certify, design, resolve
from vicopt.problem import problem_from_dict
from vicopt.sampled import check_sampled

PROBLEM = {"name": "v3-checked-once", "rate_hz": 500.0, "duration_s": 3.0, "beta": 10.0,
           "axes": {"x": {"mass": 2.0, "stiffness": [[0, 20.0], [1.0, 80.0], [2.0, 30.0]], "damping_ratio": 0.3},
                    "y": {"mass": 1.0, "stiffness": [[0, 50.0], [1.5, 10.0]], "damping_ratio": 0.5}}}


def _key(prof):
    (name, ax), = prof.axes.items()
    b = ax.extra.get("b")
    return name, id(ax.k), id(ax.d), id(b)


def test_every_v3_candidate_is_judged_once_by_each_checker(monkeypatch):
    problem = problem_from_dict(PROBLEM)
    calls = {"check": [], "check_sampled": []}
    alive = []  # the judged profiles, kept so that no array id is reused

    def counting(kind, real):
        def judge(prof, storage, **kw):
            if storage == "v3" and len(prof.axes) == 1:
                alive.append(prof)
                calls[kind].append(_key(prof))
            return real(prof, storage, **kw)
        return judge

    monkeypatch.setattr(certify, "check", counting("check", check))
    monkeypatch.setattr(certify, "check_sampled", counting("check_sampled", check_sampled))
    res = design(problem, resolve(problem, {"storage": "v3"}))
    monkeypatch.undo()
    for kind, keys in calls.items():
        assert keys, kind
        repeated = sorted({k[0] for k in keys if keys.count(k) > 1})
        assert not repeated, f"{kind}: the same axis profile judged again on axes {repeated}"
    assert res.success and res.certificate.holds, res.detail
    t, desired = problem.times(), problem.desired_profile()
    for n, a in res.profile.axes.items():  # the result is certified and held with its own b
        assert check(certify.single(t, n, a), "v3", alpha=res.alpha).holds
        assert certify.held_applies(t, desired.axes[n], a)
        assert certify.held_verdict(t, n, a, "v3", desired.axes[n]) == ""
