"""``report.json``, ``report.md``, ``balance.png`` and ``impedance.png`` of an audit, written all
or nothing: into a staged directory beside OUTDIR that replaces it at the end (vicopt.atomic).

OUTDIR may not exist yet, be an empty directory, or hold an earlier audit's output (its
``report.json`` says ``"kind": "vicopt-audit"`` and it holds only these files), which is then
replaced as a whole; anything else is refused, as is an OUTDIR that is the log or lies inside
a log directory.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Dict, List

import numpy as np

from ..errors import InputError
from . import AuditOutcome

FILES = ("report.json", "report.md", "balance.png", "impedance.png")


def check_outdir(out: Path, log: Path) -> None:
    """Refuse an OUTDIR that is not new, empty, or an earlier audit output (module docstring)."""
    out_r, log_r = out.resolve(), log.resolve()
    if out_r == log_r or log_r in out_r.parents:
        raise InputError("-o", str(out), "is the log or inside it; choose another output directory")
    if not out.exists():
        return
    if not out.is_dir():
        raise InputError("-o", str(out), "exists and is not a directory")
    names = {p.name for p in out.iterdir()}
    if not names:
        return
    rep = out / "report.json"
    try:
        kind = json.loads(rep.read_text()).get("kind") if rep.is_file() else None
    except (OSError, ValueError, AttributeError):
        kind = None
    if kind != "vicopt-audit" or not names <= set(FILES):
        raise InputError("-o", str(out), "exists and is not an earlier vicopt audit output (refusing to replace it)")


def to_json(obj: object) -> str:
    """JSON text; non-finite floats as null, numpy scalars as numbers."""
    def clean(o):
        if isinstance(o, (bool, np.bool_)):
            return bool(o)
        if isinstance(o, (int, np.integer)):
            return int(o)
        if isinstance(o, (float, np.floating)):
            return float(o) if np.isfinite(o) else None
        if isinstance(o, dict):
            return {str(k): clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return o
    return json.dumps(clean(obj), indent=2) + "\n"


def _fmt(x, spec=".4g") -> str:
    if x is None:
        return "-"
    if isinstance(x, float) and not np.isfinite(x):
        return str(x)
    return format(x, spec)


def markdown(rep: Dict[str, object]) -> str:
    """The audit report (the dict of :func:`vicopt.audit.run_audit`) as the Markdown of ``report.md``: verdict, log,
    data quality, balance per storage, intervals, checker rows."""
    log = rep["log"]
    v = rep["verdict"]
    L: List[str] = [f"# Passivity audit of `{Path(log['path']).name}`", ""]
    L.append(f"**Verdict: {'passive' if v['passive'] else 'NOT passive'}** along the recorded trajectory "
             f"({', '.join(s.upper() for s in v['storages_holding']) or 'no storage function'} balance holds "
             f"within rtol = {rep['tolerance']['rtol']:g} of max V; exit status {v['exit_code']}).")
    L.append("")
    L.append(f"- log: {log['format']}" + (f" ({log['storage_plugin']}), topic `{log['topic']}`, type "
                                           f"`{log['message_type']}`" if log["format"] == "rosbag2" else ""))
    q = rep["quality"]
    L.append(f"- samples: {q['kept']} kept of {q['rows']}, {q['segments']} segment(s), duration "
             f"{_fmt(log['duration_s'], '.6g')} s, nominal period {_fmt(1e3 * log['nominal_period_s'], '.6g')} ms; "
             f"stamps: {log['stamps']}")
    L.append(f"- axes: {', '.join(rep['axes'])}; storage(s): {', '.join(s.upper() for s in rep['storages'])}"
             + (f"; alpha = {rep['alpha']:.6g} 1/s ({rep['alpha_source']})" if rep.get("alpha") else ""))
    if log["format"] == "rosbag2":
        L.append("- impedance used: " + ", ".join(f"{k} {n}" for k, n in log["impedance_source"].items() if n))
    L.append("")
    L.append("## Findings on the log")
    L.append("")
    L.extend([f"- {x}" for x in rep["findings"]]
             or ["- none: stamps regular, no gap, no duplicate, no non-finite value"])
    L.append("")
    L.append("## Storage balance")
    L.append("")
    L.append("B(t) = int r f dt - (V(t) - V(0)) over the recorded samples (gaps excluded); an *interval* is a fall "
             "of B below an earlier value by more than the tolerance (storage rose more than the port supplied).")
    L.append("")
    L.append("| storage | series | V_max [J] | supplied [J] | B_min [J] | at t [s] | B_final [J] | worst fall [J] "
             "| relative | intervals | holds |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for s, res in rep["balance"].items():
        for name, row in [("total", res["total"])] + list(res["per_axis"].items()):
            L.append(f"| {s.upper()} | {name} | {_fmt(row['storage_max'])} | {_fmt(row['supplied_energy_j'])} | "
                     f"{_fmt(row['storage_balance_min'])} | {_fmt(row['storage_balance_min_t_s'], '.6g')} | "
                     f"{_fmt(row['storage_balance_final'])} | {_fmt(row['worst_fall_j'])} | "
                     f"{_fmt(row['worst_fall_relative'], '.3g')} | {row['intervals_count']} | {row['holds']} |")
    for s, res in rep["balance"].items():
        items = res["total"]["intervals"]
        if not items:
            continue
        L.append("")
        L.append(f"### {s.upper()}: intervals where the storage rose more than the port supplied (total)")
        L.append("")
        L.append("| from t [s] | to t [s] | worst at t [s] | size [J] | relative to V_max |")
        L.append("|---|---|---|---|---|")
        top = sorted(items, key=lambda x: -x["size_j"])[:20]
        for it in sorted(top, key=lambda x: x["t_start_s"]):
            L.append(f"| {it['t_start_s']:.6g} | {_fmt(it['t_end_s'], '.6g') if it['recovered'] else 'end of log'} | "
                     f"{it['t_worst_s']:.6g} | {it['size_j']:.4g} | {_fmt(it['size_relative'], '.3g')} |")
        if len(items) > 20 or res["total"]["intervals_truncated"]:
            L.append("")
            L.append(f"({res['total']['intervals_count']} intervals in all; the 20 largest are listed, report.json "
                     "has more)")
    gaps = q["gap_list"]
    if gaps:
        L.append("")
        L.append("### Gaps (excluded from the integral)")
        L.append("")
        L.append("| after t [s] | before t [s] | duration [s] | missing samples |")
        L.append("|---|---|---|---|")
        for g in gaps[:20]:
            L.append(f"| {g['t_before_s']:.6g} | {g['t_after_s']:.6g} | {g['duration_s']:.6g} | "
                     f"{g['missing_samples']} |")
        if q["gaps"] > 20:
            L.append(f"({q['gaps']} gaps in all)")
    L.append("")
    L.append("## Checker on the applied K, D")
    L.append("")
    ck = rep["checker"]
    L.append(f"Conditions of vicopt check on the recorded k, d of each segment, on the nominal period "
             f"({ck['windows']} window(s) of up to {ck['window_samples']} samples).")
    L.append("")
    L.append("| storage | axis | condition | min margin | at t [s] | min relative | violations | holds |")
    L.append("|---|---|---|---|---|---|---|---|")
    for s, res in ck["by_storage"].items():
        for r in res["rows"]:
            L.append(f"| {s.upper()} | {r['axis']} | {r['condition']} | {r['min_margin']:.4g} | {r['t_min_s']:.6g} | "
                     f"{r['min_relative']:.3g} | {r['violations']} | {r['holds']} |")
    L.append("")
    L.append("![balance](balance.png)")
    L.append("")
    L.append("![impedance](impedance.png)")
    L.append("")
    return "\n".join(L)


def plot(outcome: AuditOutcome, outdir: Path) -> None:
    """Write ``balance.png`` (per storage: V(t) [J] and the balance [J], intervals red, gaps grey) and
    ``impedance.png`` (applied k and d per axis, min/max envelopes) into ``outdir``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def _save(fig, path):
        fig.savefig(path, format="png", dpi=120)
        plt.close(fig)

    au = outcome.audit
    rep = outcome.report
    gaps = rep["quality"]["gap_list"]
    tracks = au.tracks
    fig, axs = plt.subplots(2 * len(tracks), 1, figsize=(9, 5.6 * len(tracks) + 0.4), squeeze=False, sharex=True)
    for j, tr in enumerate(tracks):
        ax, av = axs[2 * j, 0], axs[2 * j + 1, 0]
        t, lo, hi = tr.env_V.arrays()
        av.fill_between(t, lo, hi, color="C0", alpha=0.35, lw=0)
        av.plot(t, hi, color="C0", lw=0.8, label="total")
        for i, a in enumerate(tr.axes):
            ta, la, ha = tr.env_Vax[i].arrays()
            av.plot(ta, ha, lw=0.7, label=a, color=f"C{i + 1}")
        av.set_ylabel(f"{tr.storage.upper()}(t) [J]")
        av.grid(True, alpha=0.3)
        t, lo, hi = tr.env_B.arrays()
        ax.fill_between(t, lo, hi, color="C0", alpha=0.35, lw=0)
        ax.plot(t, 0.5 * (lo + hi), color="C0", lw=1.0, label="total")
        for i, a in enumerate(tr.axes):
            ta, la, ha = tr.env_Bax[i].arrays()
            ax.plot(ta, 0.5 * (la + ha), lw=0.7, label=a, color=f"C{i + 1}")
        ax.axhline(0.0, color="k", lw=0.7)
        res = rep["balance"][tr.storage]["total"]
        for it in res["intervals"][:200]:
            ax.axvspan(it["t_start_s"], it["t_end_s"] if it["t_end_s"] is not None else t[-1], color="red",
                       alpha=0.15, lw=0)
        for g in gaps[:200]:
            for x in (ax, av):
                x.axvspan(g["t_before_s"], g["t_after_s"], color="0.6", alpha=0.4, lw=0)
        ax.set_ylabel(f"{tr.storage.upper()} balance [J]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axs[-1, 0].set_xlabel("t [s]  (red: balance fell beyond tolerance; grey: gaps)")
    fig.tight_layout()
    _save(fig, outdir / "balance.png")

    fig, (ak, ad) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    for i, a in enumerate(au.axes):
        t, lo, hi = au.env_k[i].arrays()
        ak.fill_between(t, lo, hi, color=f"C{i}", alpha=0.3, lw=0)
        ak.plot(t, hi, color=f"C{i}", lw=0.8, label=a)
        t, lo, hi = au.env_d[i].arrays()
        ad.fill_between(t, lo, hi, color=f"C{i}", alpha=0.3, lw=0)
        ad.plot(t, hi, color=f"C{i}", lw=0.8, label=a)
    ak.set_ylabel("k [N/m] (N m/rad)")
    ad.set_ylabel("d [N s/m] (N m s/rad)")
    ad.set_xlabel("t [s]")
    for x in (ak, ad):
        x.grid(True, alpha=0.3)
    ak.legend(loc="best", fontsize=7)
    fig.tight_layout()
    _save(fig, outdir / "impedance.png")


def write_outputs(outcome: AuditOutcome, out: Path, log: Path) -> None:
    """Write report.json, report.md and the two figures into ``out``, all or nothing.

    Parameters
    ----------
    outcome : AuditOutcome
        The audit's report and its streamed state (for the figures).
    out : Path
        Output directory; a staged directory replaces it as a whole
        (:class:`vicopt.atomic.OutputSet`).
    log : Path
        The audited log, refused as an output.

    Raises
    ------
    InputError
        ``out`` is the log or inside it, is not a directory, or holds files that are not an
        earlier audit's output.
    OutputError
        ``out`` cannot be written.
    """
    from ..atomic import OutputSet

    out, log = Path(out), Path(log)
    check_outdir(out, log)
    with OutputSet(inputs=[log] if log.is_file() else []) as staged:
        stage = staged.directory(out)
        (stage / "report.json").write_text(to_json(outcome.report))
        (stage / "report.md").write_text(markdown(outcome.report))
        plot(outcome, stage)
