"""vicopt audit on clean logs: analytic balances, CSV = bag, CDR decoding against rosbags,
streaming invariance, interval detection against a brute-force reference, CLI exit codes and
all-or-nothing output."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from audit_util import MessageFactory, analytic, log_messages, write_bag, write_csv
from vicopt import storage as stg
from vicopt.audit import run_audit
from vicopt.audit import core as audit_core
from vicopt.audit import sources as audit_sources
from vicopt.export.cdr import BatchDecoder
from vicopt.audit.core import Drawdowns
from vicopt.audit.sources import quat_rotvec_error
from vicopt.cli import main
from vicopt.conditions import held_rate
from vicopt.export.msgs import VIC_CONTROLLER_STATE, make_typestore


# ---------------------------------------------------------------------- analytic balances
def test_v1_balance_of_constant_impedance_is_the_damping_dissipation(tmp_path):
    """Constant k, d: dV1/dt = edot f - d edot^2, so B_V1(T) = int d edot^2 (analytic)."""
    log = analytic(n=2501, dt=0.002)
    out = run_audit(write_csv(tmp_path / "a.csv", log), storage="v1")
    res = out.report["balance"]["v1"]
    for j, a in enumerate(log["axes"]):
        got = res["per_axis"][a]["storage_balance_final"]
        assert got == pytest.approx(log["diss_v1"][j], rel=2e-5)
    assert res["total"]["storage_balance_final"] == pytest.approx(log["diss_v1"].sum(), rel=2e-5)
    assert res["holds"] and out.exit_code == 0
    assert out.report["findings"] == []


def test_stiffness_step_with_error_injects_half_dk_e2(tmp_path):
    """k x3 at t_s while e != 0: V1 jumps by (k_new - k_old) e^2 / 2; the sampled port supplies only
    the trapezoid share dt edot (k_new - k_old) e / 2 of the jump of f: the audit finds one interval
    at t_s of that net size less the damping's dissipation over that sample, exit status 1."""
    ts = 1.5
    log = analytic(n=1501, dt=0.002, axes=("x",), k_step=(ts, 3.0), seed=3)
    i = int(round(ts / 0.002))
    e = log["e"][i, 0]
    dk = log["k"][i, 0] - log["k"][i - 1, 0]
    out = run_audit(write_csv(tmp_path / "s.csv", log), storage="v1")
    tot = out.report["balance"]["v1"]["total"]
    assert out.exit_code == 1 and not tot["holds"]
    big = [it for it in tot["intervals"] if it["size_j"] > 0.5 * 0.5 * dk * e * e]
    assert len(big) == 1
    ed = log["edot"][i, 0]
    expected = 0.5 * dk * e * e - 0.5 * 0.002 * ed * dk * e - log["d"][i, 0] * ed * ed * 0.002
    assert big[0]["size_j"] == pytest.approx(expected, rel=5e-3)
    assert abs(big[0]["t_start_s"] - (ts - 0.002)) < 1e-9 and abs(big[0]["t_worst_s"] - ts) < 0.01
    # the checker sees the stiffness rise (V1 (5): -kdot >= 0 fails)
    rows = out.report["checker"]["by_storage"]["v1"]["rows"]
    assert not [r for r in rows if r["condition"] == "(5)"][0]["holds"]


def test_v4_balance_equals_storage_module_on_whole_arrays(tmp_path):
    """The streamed V4 balance (rates per segment, chunked) equals vicopt.storage on the whole
    arrays with the checker's held_rate (the formula simulate uses), per axis."""
    log = analytic(n=3001, dt=0.002, k_step=(2.0, 0.5), seed=5)
    log["d"] = log["d"] * (1.0 + 0.3 * np.sin(log["t"]))[:, None]
    out = run_audit(write_csv(tmp_path / "v4.csv", log), storage="v4")
    t = log["t"]
    tot = np.zeros(len(t))
    for j, a in enumerate(log["axes"]):
        e, ed, k, d, m, f = (log[q][:, j] for q in ("e", "edot", "k", "d", "m", "f"))
        V = stg.v4(e, ed, k, d, m, held_rate(d, 0.002))
        B = stg.storage_balance(t, stg.port_variable(e, ed, d, m), f, V)
        tot += B
        row = out.report["balance"]["v4"]["per_axis"][a]
        assert row["storage_balance_min"] == pytest.approx(B.min(), rel=1e-9, abs=1e-15)
        assert row["storage_balance_final"] == pytest.approx(B[-1], rel=1e-9, abs=1e-15)
        assert row["storage_max"] == pytest.approx(V.max(), rel=1e-12)
    assert out.report["balance"]["v4"]["total"]["storage_balance_min"] == pytest.approx(tot.min(), rel=1e-9)


def test_streaming_chunk_size_does_not_change_the_result(tmp_path, monkeypatch):
    log = analytic(n=1200, dt=0.001, k_step=(0.6, 2.0), seed=7)
    path = write_csv(tmp_path / "c.csv", log)
    ref = run_audit(path, storage="all").report
    monkeypatch.setattr(audit_sources, "CHUNK", 7)
    monkeypatch.setattr(audit_core, "CHECK_WINDOW", 50)
    small = run_audit(path, storage="all").report
    for s in ("v1", "v2", "v4"):
        a, b = ref["balance"][s]["total"], small["balance"][s]["total"]
        for key in ("storage_balance_min", "storage_balance_final", "storage_max", "worst_fall_j", "supplied_energy_j"):
            assert b[key] == pytest.approx(a[key], rel=1e-9, abs=1e-16), (s, key)
        assert a["intervals_count"] == b["intervals_count"]
        ra = {(r["axis"], r["condition"]): r for r in ref["checker"]["by_storage"][s]["rows"]}
        for r in small["checker"]["by_storage"][s]["rows"]:
            q = ra[(r["axis"], r["condition"])]
            assert r["holds"] == q["holds"] and r["violations"] == q["violations"]
            assert r["min_margin"] == pytest.approx(q["min_margin"], rel=1e-9)


def _brute_intervals(t, B, thr):
    out, peak, pt, cur = [], -np.inf, np.nan, None
    for ti, b in zip(t, B, strict=True):
        if b >= peak:
            if cur is not None:
                cur[1] = ti
                out.append(cur)
                cur = None
            peak, pt = b, ti
        else:
            if cur is None:
                cur = [pt, None, ti, peak - b]
            elif peak - b > cur[3]:
                cur[2], cur[3] = ti, peak - b
    if cur is not None:
        out.append(cur)
    return [c for c in out if c[3] > thr]


@pytest.mark.parametrize("seed", range(6))
def test_drawdowns_match_brute_force_on_random_chunked_walks(seed):
    rng = np.random.default_rng(seed)
    n = 3000
    t = np.cumsum(rng.uniform(0.5, 1.5, n))
    B = np.cumsum(rng.normal(0.02, 1.0, n))
    thr = 2.0
    dd = Drawdowns()
    cuts = np.sort(rng.choice(np.arange(1, n), size=40, replace=False))
    for a, b in zip(np.concatenate(([0], cuts)), np.concatenate((cuts, [n])), strict=True):
        dd.feed(t[a:b], B[a:b], thr)
    items, count, worst, _ = dd.finish(thr)
    ref = _brute_intervals(t, B, thr)
    assert count == len(ref) == len(items)
    for it, r in zip(items, ref, strict=True):
        assert it.t_start_s == r[0] and it.t_end_s == r[1] and it.t_worst_s == r[2]
        assert it.size_j == pytest.approx(r[3], rel=1e-12)
    assert worst == pytest.approx(max(r[3] for r in _brute_intervals(t, B, -1.0)), rel=1e-12)


# ---------------------------------------------------------------------- bags
@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_bag_audit_equals_csv_audit_and_uses_rendered_impedance(tmp_path, storage):
    """The same analytic run as CSV and as a VicControllerState bag (rosbags-serialised, desired
    matrices twice the rendered ones): identical figures; x, y, z and the rotation axis rz."""
    axes = ("x", "y", "z", "rz")
    log = analytic(n=801, dt=0.002, axes=axes, k_step=(0.8, 2.0), seed=11)
    csv_rep = run_audit(write_csv(tmp_path / "l.csv", log), storage="all", axes=",".join(axes)).report
    bag = write_bag(tmp_path / "bag", log_messages(MessageFactory(), log), storage=storage)
    bag_rep = run_audit(bag, storage="all", axes=",".join(axes)).report
    assert bag_rep["log"]["topic"] == "/cartesian_vic_controller/status"
    assert bag_rep["log"]["impedance_source"]["stiffness: rendered"] == 801
    assert bag_rep["log"]["stamps"] == "header.stamp"
    for s in ("v1", "v2", "v4"):
        for a in axes:
            x, y = csv_rep["balance"][s]["per_axis"][a], bag_rep["balance"][s]["per_axis"][a]
            # e = desired - actual formed from poses: rounding of p + e - p, and of the rotation vector
            assert y["storage_balance_min"] == pytest.approx(x["storage_balance_min"], rel=1e-6, abs=1e-12)
            assert y["storage_max"] == pytest.approx(x["storage_max"], rel=1e-6)
            assert y["worst_fall_j"] == pytest.approx(x["worst_fall_j"], rel=1e-6, abs=1e-12)
    assert bag_rep["verdict"] == csv_rep["verdict"]


def test_orientation_error_is_the_rotation_vector_of_rd_rt():
    rng = np.random.default_rng(2)
    from scipy.spatial.transform import Rotation as R

    Ra = R.random(50, random_state=3)
    rv = rng.normal(size=(50, 3))
    rv *= (rng.uniform(0, 3.0, 50) / np.linalg.norm(rv, axis=1))[:, None]
    Rd = R.from_rotvec(rv) * Ra                       # R_d = R_err R
    got = quat_rotvec_error(Rd.as_quat(), Ra.as_quat())
    np.testing.assert_allclose(got, rv, atol=1e-10)
    # sign-flipped quaternions are the same rotations
    np.testing.assert_allclose(quat_rotvec_error(-Rd.as_quat(), Ra.as_quat()), rv, atol=1e-10)


def _random_states(fac, rng, n):
    msgs = []
    for i in range(n):
        r = rng.normal
        full = rng.random() < 0.6
        msgs.append(fac.state(10**9 + i * 2_000_000 + int(rng.integers(0, 1000)), r(size=7), r(size=6), r(size=7),
                              r(size=6), r(size=6), r(size=36), r(size=36), r(size=36),
                              r(size=36) if full else (), r(size=36) if full else (),
                              r(size=36) if rng.random() < 0.8 else (),
                              frame="b" * int(rng.integers(0, 9)), joints=int(rng.integers(0, 8)),
                              keys=tuple("k" * int(j) for j in range(int(rng.integers(0, 4))))))
    return msgs


def test_bulk_cdr_decoder_equals_rosbags_deserializer():
    store = make_typestore()
    fac = MessageFactory(store)
    rng = np.random.default_rng(0)
    msgs = _random_states(fac, rng, 60)
    raws = [store.serialize_cdr(m, VIC_CONTROLLER_STATE, little_endian=bool(i % 7)) for i, m in enumerate(msgs)]
    wanted = {p: 36 for p in audit_sources.REQUIRED + audit_sources.OPTIONAL}
    out, bad = BatchDecoder(store, VIC_CONTROLLER_STATE, wanted).decode(raws)
    assert not bad.any()
    for i, raw in enumerate(raws):
        ref = store.deserialize_cdr(raw, VIC_CONTROLLER_STATE)
        assert out["header.stamp.sec"][i] == ref.header.stamp.sec
        assert out["header.stamp.nanosec"][i] == ref.header.stamp.nanosec
        for name in ("desired_pose", "pose"):
            p = getattr(ref, name)
            exp = [p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y, p.orientation.z,
                   p.orientation.w]
            assert out[name][i].tolist() == exp
        for name in ("desired_velocity", "velocity"):
            v = getattr(ref, name)
            assert out[name][i].tolist() == [v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z]
        w = ref.wrench
        assert out["wrench"][i].tolist() == [w.force.x, w.force.y, w.force.z, w.torque.x, w.torque.y, w.torque.z]
        for base in ("inertia", "damping", "stiffness"):
            for pre in ("desired", "rendered"):
                cnt, vals = out[f"{pre}_{base}.data"]
                data = getattr(ref, f"{pre}_{base}").data
                assert cnt[i] == len(data)
                if len(data):
                    assert vals[i].tolist() == data.tolist()
                else:
                    assert np.isnan(vals[i]).all()
    # truncation anywhere before the last wanted field is detected, never read past the end
    cut = [raws[3][:n] for n in (0, 3, 40, 200, 900, len(raws[3]) // 2)]
    _, bad = BatchDecoder(store, VIC_CONTROLLER_STATE, wanted).decode(cut + raws[:2])
    assert bad.tolist() == [True] * len(cut) + [False, False]


def test_template_encoder_bytes_equal_rosbags_serializer():
    from vicopt.export.vicstate import ROW_FIELDS, state_encoder

    store = make_typestore()
    rng = np.random.default_rng(4)
    for rendered in (True, False):
        enc = state_encoder(store, rendered, frame_id="world")
        n = 5
        cols = {(k + ".data" if w == 36 else k): rng.normal(size=(n, w)) for k, w in ROW_FIELDS.items()}
        if rendered:
            for k in ("rendered_inertia", "rendered_damping", "rendered_stiffness"):
                cols[k + ".data"] = rng.normal(size=(n, 36))
        ns = 1_700_000_000 * 10**9 + np.arange(n) * 2_000_000
        cols["header.stamp.sec"], cols["header.stamp.nanosec"] = ns // 10**9, ns % 10**9
        rows = enc.encode(cols)
        T = store.types
        for i in range(n):
            ref = store.deserialize_cdr(rows[i].tobytes(), VIC_CONTROLLER_STATE)
            assert ref.header.stamp.sec * 10**9 + ref.header.stamp.nanosec == ns[i]
            assert ref.desired_stiffness.data.tolist() == cols["desired_stiffness.data"][i].tolist()
            assert ref.wrench.torque.z == cols["wrench"][i][5]
            assert len(ref.rendered_damping.data) == (36 if rendered else 0)
            again = store.serialize_cdr(ref, VIC_CONTROLLER_STATE)
            assert again == rows[i].tobytes()
        del T


# ---------------------------------------------------------------------- CLI
def test_cli_exit_codes_and_outputs(tmp_path, capsys):
    good = write_csv(tmp_path / "good.csv", analytic(n=600, seed=1))
    bad = write_csv(tmp_path / "bad.csv", analytic(n=900, axes=("x",), k_step=(1.0, 4.0), seed=2))
    assert main(["audit", str(good), "-o", str(tmp_path / "g")]) == 0
    files = sorted(p.name for p in (tmp_path / "g").iterdir())
    assert files == ["balance.png", "impedance.png", "report.json", "report.md"]
    rep = json.loads((tmp_path / "g" / "report.json").read_text())
    assert rep["kind"] == "vicopt-audit" and rep["verdict"]["passive"]
    assert main(["audit", str(bad), "-o", str(tmp_path / "b"), "--axes", "x"]) == 1
    assert "DOES NOT HOLD" in capsys.readouterr().out
    # an earlier audit output is replaced whole
    assert main(["audit", str(bad), "-o", str(tmp_path / "g"), "--axes", "x"]) == 1
    assert json.loads((tmp_path / "g" / "report.json").read_text())["verdict"]["passive"] is False


@pytest.mark.parametrize("case", ["missing_column", "not_a_number", "no_log", "bad_axes", "foreign_outdir",
                                  "ragged_row", "one_sample", "output_inside_bag", "bad_storage_file"])
def test_cli_bad_input_one_line_exit_2_nothing_written(tmp_path, capsys, case):
    log = analytic(n=50, axes=("x",), seed=1)
    path = write_csv(tmp_path / "l.csv", log)
    out = tmp_path / "out"
    args = ["audit", str(path), "-o", str(out), "--axes", "x"]
    if case == "missing_column":
        path.write_text(path.read_text().replace("edot_x", "edotx"))
    elif case == "not_a_number":
        write_csv(path, log, cell=lambda i, nm, c: "abc" if (i == 7 and nm == "f_x") else c)
    elif case == "no_log":
        args[1] = str(tmp_path / "nope.csv")
    elif case == "bad_axes":
        args[-1] = "x,q"
    elif case == "foreign_outdir":
        out.mkdir()
        (out / "precious.txt").write_text("keep")
    elif case == "ragged_row":
        path.write_text(path.read_text() + "1.0,2.0\n")
    elif case == "one_sample":
        write_csv(path, log, rows=[0])
    elif case == "output_inside_bag":
        bag = write_bag(tmp_path / "bag", log_messages(MessageFactory(), analytic(n=5, axes=("x",)))[:5])
        args = ["audit", str(bag), "-o", str(bag / "out")]
        out = bag / "out"
    elif case == "bad_storage_file":
        bag = write_bag(tmp_path / "bag", log_messages(MessageFactory(), analytic(n=5, axes=("x",)))[:5])
        db = next(bag.glob("*.db3"))
        args = ["audit", str(db), "-o", str(out)]
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("vicopt audit: error:")
    if case == "foreign_outdir":
        assert sorted(p.name for p in out.iterdir()) == ["precious.txt"]
    else:
        assert not out.exists()
    assert not [p for p in out.parent.iterdir() if p.name.startswith(".out.")]


def test_topic_found_by_type_and_ambiguity_refused(tmp_path, capsys):
    fac = MessageFactory()
    log = analytic(n=40, axes=("x",), seed=1)
    items = log_messages(fac, log)
    T = fac.T
    strings = [(ns, T["std_msgs/msg/String"](data="hello")) for ns, _ in items[:5]]
    bag = write_bag(tmp_path / "b1", items, topic="/robot/vic/status",
                    extra_topics=[("/chatter", "std_msgs/msg/String", strings)])
    rep = run_audit(bag, axes="x").report
    assert rep["log"]["topic"] == "/robot/vic/status"
    assert rep["log"]["ignored_topics"] == ["/chatter [std_msgs/msg/String]"]
    assert any("other topics in the bag ignored" in x for x in rep["findings"])
    two = write_bag(tmp_path / "b2", items, extra_topics=[("/other/status", VIC_CONTROLLER_STATE, items)])
    assert main(["audit", str(two), "-o", str(tmp_path / "o")]) == 2
    assert "several VicControllerState topics" in capsys.readouterr().err
    assert main(["audit", str(two), "-o", str(tmp_path / "o"), "--topic", "/other/status", "--axes", "x"]) == 0
    assert main(["audit", str(two), "-o", str(tmp_path / "o2"), "--topic", "/nope"]) == 2
    shutil.rmtree(tmp_path / "o")
