"""``vicopt check PROBLEM.yaml PROFILE.csv --storage v1|v2|v3|v4|v3-held [--sampled]``.

With ``--sampled`` (V2, V4, v3-held, V3) the verdict and exit status are those of the sampled-data
certificate of :mod:`vicopt.sampled` (the profile held over each period, as a controller applies
it); the sample certificate is printed above it for reference. ``v3-held`` is the storage of
the V3 family (23) that certifies V4-type profiles as held: b = (1 - epsilon) d with epsilon
from the profile (:func:`vicopt.sampled.held_storage`); its sample certificate is V3 with that b.
``v3 --sampled`` is the same held V3 storage with the profile's own b column (what a V3 design
writes; :func:`vicopt.sampled.held_storage_b`): a profile without one is refused (exit 2).
``--hold torque`` (with ``--sampled``) checks the loop of a controller that holds its whole
command over the period instead of the impedance (:mod:`vicopt.sampled.torque`, docs/sampled.md
"A held torque").
"""

from __future__ import annotations

import json

from ..errors import InputError, SolveError
from ._checks import check_alpha, check_rtol
from ..conditions import DEFAULT_RTOL, STORAGES, Certificate, check
from ..problem import load_problem
from ..sampled import HELD_STORAGE, PROFILE_B_STORAGE, SAMPLED_CHECKS, held_b_profile, require_b_column
from ..profile_io import read_profile_csv, write_text_atomic
from ._vocabulary import add_problem_and_profile

NAME = "check"
HELP = "check a profile CSV against the V1, V2, V3 or V4 passivity conditions"
ORDER = 20


def add_arguments(p) -> None:
    add_problem_and_profile(p)
    p.add_argument("--storage", required=True, choices=list(STORAGES) + [HELD_STORAGE],
                   help="storage function: v1..v4 (paper), or v3-held, the V3 (23) storage with "
                        "b = (1 - eps) d that certifies V4-type profiles as held (docs/sampled.md)")
    p.add_argument("--rtol", type=float, default=DEFAULT_RTOL,
                   help="tolerance relative to each condition's scale (default %(default)g)")
    p.add_argument("--alpha", type=float, default=None, help="alpha of V2 [1/s] (default: the profile's min d / max m, "
                   "or the problem's min desired d / max m where that one holds)")
    p.add_argument("--json", default=None, help="also write the margins to this JSON file")
    p.add_argument("--sampled", action="store_true",
                   help="certify the zero-order-hold profile (v2, v4, v3-held; v3: the held V3 storage with "
                        "the profile's own b column, a V3 design): one exact condition per period "
                        "(docs/sampled.md); the exit status is this verdict")
    p.add_argument("--force", default="held", choices=["held", "none"],
                   help="with --sampled: external force held over each period (default) or none")
    p.add_argument("--hold", default=None, choices=["impedance", "torque"],
                   help="with --sampled: what the controller holds over a period, the impedance with "
                        "continuous feedback (default) or its whole torque (docs/sampled.md, 'A held torque')")


def format_certificate(cert: Certificate) -> str:
    head = f"storage {cert.storage}: {'HOLDS' if cert.holds else 'FAILS'} (rtol {cert.rtol:g}"
    head += f", alpha {cert.alpha:.6g} 1/s)" if cert.alpha is not None else ")"
    lines = [head, f"{'axis':<5} {'cond':<6} {'min margin':>12} {'at t [s]':>10} {'relative':>11} "
                   f"{'violations':>10}  status  formula"]
    for r in cert.rows():
        note = f"  [{r['note']}]" if r["note"] else ""
        if r["relative_to"] == "reference":  # vicopt.conditions: scale 0 on the whole axis
            note += "  [scale 0 on the axis: tolerance 0, relative to the one-sample reference scale]"
        lines.append(f"{r['axis']:<5} {r['condition']:<6} {r['min_margin']:>12.4g} {r['t_min_s']:>10.3f} "
                     f"{r['min_relative']:>11.3g} {r['violations']:>10d}  {'ok' if r['holds'] else 'FAIL':<6}  "
                     f"{r['formula']}{note}")
    return "\n".join(lines)


def run(args) -> int:
    check_rtol(args.rtol)
    check_alpha(args.alpha)
    if args.sampled and args.storage not in SAMPLED_CHECKS:
        raise InputError("--storage", args.storage, f"--sampled supports {', '.join(SAMPLED_CHECKS)}")
    if args.hold is not None and not args.sampled:
        raise InputError("--hold", args.hold, "needs --sampled (it chooses the loop of the sampled check)")
    problem = load_problem(args.problem)
    profile = read_profile_csv(args.profile, problem)
    if args.sampled and args.storage == PROFILE_B_STORAGE:
        require_b_column(profile, "--storage")  # before anything is printed: one line, exit 2
    if args.storage == HELD_STORAGE:
        # V3 (27) on the samples with the held storage's b = (1 - eps) d, eps per axis
        with_b = held_b_profile(profile)
        eps = ", ".join(f"{n} {e:.4g}" for n, e in with_b[1].items())
        print(f"v3-held: V3 (23) with b = (1 - eps) d, eps per axis: {eps}")
        cert = check(with_b[0], "v3", rtol=args.rtol, alpha=args.alpha)
    else:
        cert = check(profile, args.storage, rtol=args.rtol, alpha=args.alpha)
    if args.storage == "v2" and args.alpha is None and not cert.holds:
        # V2 holds when some alpha satisfies (12) and (13); besides the profile's own alpha, try the
        # problem's (min desired d / max m), the one filter (19) and the designer run with
        other = check(profile, "v2", rtol=args.rtol, alpha=problem.alpha())
        if other.holds:
            cert = other
            print(f"V2 fails with the profile's alpha (min d / max m) and holds with the problem's alpha "
                  f"{problem.alpha():.6g} 1/s (min of the desired d / max m):")
    sampled = None
    if args.sampled:
        from ..sampled import check_sampled, format_sampled
        alpha = cert.alpha if args.storage == "v2" else args.alpha  # V2: the alpha that was tried last
        if args.storage == PROFILE_B_STORAGE:
            print("v3 --sampled: the held V3 storage (23) with the profile's own b column (docs/sampled.md)")
        if args.hold == "torque":
            from ..sampled.torque import check_held_torque
            sampled = check_held_torque(profile, args.storage, rtol=args.rtol, alpha=alpha, force=args.force)
        else:
            sampled = check_sampled(profile, args.storage, rtol=args.rtol, alpha=alpha, force=args.force)
    print(format_certificate(cert))
    if sampled is not None:
        if args.hold == "torque":
            print("held torque: the whole command of t_n held over the period (vicopt.sampled.torque)")
        print(format_sampled(sampled))
    if args.json:
        doc = {"storage": cert.storage, "holds": cert.holds, "rtol": cert.rtol, "alpha": cert.alpha,
               "margins": cert.rows()}
        if sampled is not None:
            doc["sampled"] = {**sampled.to_dict(), "hold": args.hold or "impedance"}
        try:
            text = json.dumps(doc, indent=2, allow_nan=False)  # -Infinity and NaN are not JSON
        except ValueError:
            raise SolveError("a margin is not a finite number; --json not written") from None
        write_text_atomic(args.json, text, "--json")
    return (0 if sampled.holds else 1) if sampled is not None else (0 if cert.holds else 1)
