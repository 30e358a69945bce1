"""vicopt audit on the faults real recordings have: each gets a clear report line and no
traceback, the figures stay right; a truncated or corrupt bag is one line and exit 2.

Bags are built in the tests with rosbags' own types and serializer (audit_util)."""

from __future__ import annotations

import numpy as np
import pytest

from audit_util import START_NS, MessageFactory, analytic, log_messages, write_bag, write_csv
from vicopt.audit import run_audit
from vicopt.cli import main


def _v1_final_total(rep):
    return rep["balance"]["v1"]["total"]["storage_balance_final"]


@pytest.fixture(scope="module")
def base():
    return analytic(n=1201, dt=0.002, seed=21)


def test_jittered_stamps_are_integrated_on_the_actual_times(tmp_path):
    """Stamps jittered by up to +-20 % of the 2 ms period (intervals 1.2 .. 2.8 ms), the samples being
    the analytic trajectory at those times: the V1 balance still equals int d edot^2 (trapezoid on the
    actual stamps), and
    the jitter is reported, with no gap."""
    rng = np.random.default_rng(1)
    n = 1201
    t = np.arange(n) * 0.002
    t[1:-1] += rng.uniform(-0.0004, 0.0004, n - 2)
    log = analytic(seed=21, times=t)
    rep = run_audit(write_csv(tmp_path / "j.csv", log), storage="v1").report
    assert _v1_final_total(rep) == pytest.approx(log["diss_v1"].sum(), rel=1e-4)
    assert rep["quality"]["jitter"]["jittered"] > 100
    assert any("off the nominal period" in x for x in rep["findings"])
    assert rep["quality"]["gaps"] == 0


def test_dropped_messages_are_gaps_excluded_never_bridged(tmp_path, base):
    """Drop 40 consecutive messages: one gap reported with its times and missing count; the balance
    is the sum of the two segments' balances (nothing integrated across the gap)."""
    keep = [i for i in range(1201) if not 500 <= i < 540]
    rep = run_audit(write_csv(tmp_path / "g.csv", base, rows=keep), storage="v1").report
    q = rep["quality"]
    assert q["gaps"] == 1 and q["segments"] == 2
    g = q["gap_list"][0]
    assert g["t_before_s"] == pytest.approx(499 * 0.002) and g["t_after_s"] == pytest.approx(540 * 0.002)
    assert g["missing_samples"] == 40
    assert any("gap(s)" in x and "excluded from the integral" in x for x in rep["findings"])
    a = run_audit(write_csv(tmp_path / "a.csv", base, rows=range(500)), storage="v1").report
    b = run_audit(write_csv(tmp_path / "b.csv", base, rows=range(540, 1201)), storage="v1").report
    assert _v1_final_total(rep) == pytest.approx(_v1_final_total(a) + _v1_final_total(b), rel=1e-12)
    # bridging the gap with the trapezoid would have differed
    bridged = run_audit(write_csv(tmp_path / "br.csv", base, rows=keep), storage="v1", gap_factor=100.0).report
    assert abs(_v1_final_total(bridged) - _v1_final_total(rep)) > 1e-6 * abs(_v1_final_total(rep))
    assert len(rep["balance"]["v1"]["gap_storage_jumps_j"]) == 1


def test_duplicates_and_out_of_order_stamps_dropped_and_counted(tmp_path, base):
    order = list(range(1201))
    order.insert(300, 300)          # identical duplicate
    order.insert(601, 598)          # out of order (an older sample arriving late)
    clean = run_audit(write_csv(tmp_path / "c.csv", base), storage="v1").report
    path = write_csv(tmp_path / "d.csv", base, rows=order)
    # a duplicate stamp with different values: rewrite the f of the second copy of row 900
    text = path.read_text().splitlines()
    line = text[1 + 900 + 2]        # header + two inserted rows before it
    text.insert(1 + 900 + 3, line.replace(line.split(",")[3], "123.0"))
    path.write_text("\n".join(text) + "\n")
    rep = run_audit(path, storage="v1").report
    q = rep["quality"]
    assert q["duplicates_identical"] == 1 and q["duplicates_different"] == 1 and q["out_of_order"] == 1
    assert q["kept"] == 1201 and q["gaps"] == 0
    assert _v1_final_total(rep) == pytest.approx(_v1_final_total(clean), rel=1e-14)
    lines = " | ".join(rep["findings"])
    assert "identical content dropped" in lines and "different values dropped" in lines and "out of order" in lines


def test_nan_fields_drop_the_sample_and_leave_a_reported_gap(tmp_path, base):
    bad = {200: "f_y", 201: "f_y", 700: "k_z"}
    path = write_csv(tmp_path / "n.csv", base,
                     cell=lambda i, nm, c: ("nan" if nm == bad.get(i) else ("" if (i == 900 and nm == "e_x") else c)))
    rep = run_audit(path, storage="v1").report
    q = rep["quality"]
    assert q["nonfinite"] == 4
    assert q["nonfinite_by_quantity"] == {"f": 2, "k": 1, "e": 1}
    assert q["gaps"] == 3 and q["kept"] == 1197
    assert any("non-finite field" in x and "first at t = 0.4 s" in x for x in rep["findings"])


def _bag_items(n=301, rendered=True, seed=21):
    fac = MessageFactory()
    log = analytic(n=n, dt=0.002, seed=seed)
    return fac, log, log_messages(fac, log, rendered=rendered)


def test_empty_optional_rendered_fields_fall_back_to_desired(tmp_path):
    fac, log, items = _bag_items()
    _, _, plain = _bag_items(rendered=False)
    mixed = items[:150] + plain[150:]     # rendered present, then empty (desired = the applied values)
    rep = run_audit(write_bag(tmp_path / "m", mixed), storage="v1").report
    src = rep["log"]["impedance_source"]
    assert src["stiffness: rendered"] == 150 and src["stiffness: desired"] == 151
    assert any("rendered_stiffness used in 150" in x for x in rep["findings"])
    ref = run_audit(write_csv(tmp_path / "r.csv", log), storage="v1").report
    assert _v1_final_total(rep) == pytest.approx(_v1_final_total(ref), rel=1e-6)


def test_other_topics_and_zero_stamps(tmp_path):
    fac, log, items = _bag_items()
    T = fac.T
    chatter = [(ns, T["std_msgs/msg/String"](data="x" * (i % 5))) for i, (ns, _) in enumerate(items[::10])]
    # zero header stamps on two messages: dropped, counted
    zeroed = list(items)
    for i in (50, 51):
        ns, msg = zeroed[i]
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
    bag = write_bag(tmp_path / "o", zeroed, extra_topics=[("/chatter", "std_msgs/msg/String", chatter)],
                    storage="mcap")
    rep = run_audit(bag, storage="v1").report
    assert rep["log"]["ignored_topics"] == ["/chatter [std_msgs/msg/String]"]
    assert rep["log"]["reader_counts"] == {"zero header stamp": 2}
    assert rep["quality"]["kept"] == 299 and rep["quality"]["gaps"] == 1
    lines = " | ".join(rep["findings"])
    assert "zero header stamp" in lines and "other topics in the bag ignored" in lines


def test_receive_times_used_when_the_first_stamp_is_zero(tmp_path):
    fac, log, items = _bag_items(n=101)
    for _, msg in items:
        msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 0
    rep = run_audit(write_bag(tmp_path / "z", items), storage="v1").report
    assert rep["log"]["stamps"].startswith("bag receive time")
    assert rep["quality"]["kept"] == 101 and rep["log"]["t0_ns"] == START_NS


@pytest.mark.parametrize("fault", ["truncated_db", "garbage_db", "no_metadata", "truncated_message", "mcap_cut",
                                   "empty_dir"])
def test_corrupt_bag_one_line_exit_2(tmp_path, capsys, fault):
    fac, log, items = _bag_items(n=400)
    storage = "mcap" if fault == "mcap_cut" else "sqlite3"
    if fault == "truncated_message":
        bag = write_bag(tmp_path / "bag", items, raw_override=lambda i, raw: raw[:700] if i == 123 else raw)
    else:
        bag = write_bag(tmp_path / "bag", items, storage=storage)
    if fault == "truncated_db":
        db = next(bag.glob("*.db3"))
        db.write_bytes(db.read_bytes()[: db.stat().st_size // 3])
    elif fault == "garbage_db":
        db = next(bag.glob("*.db3"))
        data = bytearray(db.read_bytes())
        data[100:4000] = b"\xff" * 3900
        db.write_bytes(bytes(data))
    elif fault == "no_metadata":
        (bag / "metadata.yaml").unlink()
    elif fault == "mcap_cut":
        f = next(bag.glob("*.mcap"))
        f.write_bytes(f.read_bytes()[: f.stat().st_size // 2])
    elif fault == "empty_dir":
        bag = tmp_path / "empty"
        bag.mkdir()
    out = tmp_path / "out"
    code = main(["audit", str(bag), "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and err.startswith("vicopt audit: error: LOG")
    assert not out.exists()
    if fault == "truncated_message":
        assert "message 123" in err


def test_other_version_of_the_message_read_from_the_bags_definition(tmp_path):
    """A bag written with another version of VicControllerState (the upstream package's later
    fields: desired_wrench, has_valid_wrench, twist_command instead of robot_command_twist) is
    decoded from the definition stored in the bag, with the same figures as the CSV log."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from vicopt.export.msgs import KEY_VALUES, MSG_TEXT, VIC_CONTROLLER_STATE

    text = (MSG_TEXT[VIC_CONTROLLER_STATE]
            .replace("geometry_msgs/Accel desired_acceleration\n",
                     "geometry_msgs/Accel desired_acceleration\ngeometry_msgs/Wrench desired_wrench\n")
            .replace("geometry_msgs/Wrench wrench\n", "bool has_valid_wrench\ngeometry_msgs/Wrench wrench\n")
            .replace("geometry_msgs/Twist robot_command_twist\n", "float64[] twist_command\n"))
    store = get_typestore(Stores.ROS2_JAZZY)
    types = get_types_from_msg(MSG_TEXT[KEY_VALUES], KEY_VALUES)
    types.update(get_types_from_msg(text, VIC_CONTROLLER_STATE))
    store.register(types)
    fac = MessageFactory(store)
    T = fac.T
    log = analytic(n=301, dt=0.002, seed=21)
    items = []
    for ns, msg in log_messages(MessageFactory(), log):
        kw = {k: getattr(msg, k) for k in msg.__dataclass_fields__ if k != "robot_command_twist"}
        kw = {k: (fac.f64(v.data) if hasattr(v, "layout") else v) for k, v in kw.items()}
        for name in ("desired_pose", "pose"):
            p = kw[name]
            kw[name] = fac.pose([p.position.x, p.position.y, p.position.z, p.orientation.x, p.orientation.y,
                                 p.orientation.z, p.orientation.w])
        for name in ("desired_velocity", "velocity"):
            v = kw[name]
            kw[name] = fac.twist([v.linear.x, v.linear.y, v.linear.z, v.angular.x, v.angular.y, v.angular.z])
        for name in ("desired_acceleration", "acceleration"):
            kw[name] = fac.accel([0.0] * 6)
        w = kw["wrench"]
        kw["wrench"] = T["geometry_msgs/msg/Wrench"](force=fac.vec([w.force.x, w.force.y, w.force.z]),
                                                     torque=fac.vec([w.torque.x, w.torque.y, w.torque.z]))
        kw["header"] = fac.header(ns)
        kw["control_mode"] = T["std_msgs/msg/String"](data="impedance")
        kw["diagnostic_data"] = T[KEY_VALUES](header=fac.header(ns, ""), keys=[], values=np.zeros(0))
        kw["desired_wrench"] = T["geometry_msgs/msg/Wrench"](force=fac.vec([9.0, 9.0, 9.0]),
                                                             torque=fac.vec([9.0, 9.0, 9.0]))
        kw["has_valid_wrench"] = True
        kw["twist_command"] = np.arange(6, dtype=float)
        items.append((ns, T[VIC_CONTROLLER_STATE](**kw)))
    bag = write_bag(tmp_path / "v", items, store=store)
    rep = run_audit(bag, storage="v1").report
    ref = run_audit(write_csv(tmp_path / "r.csv", log), storage="v1").report
    assert rep["quality"]["kept"] == 301 and rep["findings"] == []
    assert _v1_final_total(rep) == pytest.approx(_v1_final_total(ref), rel=1e-6)
