"""Real robots' logs: adapters and column maps, repeated and out-of-order rows, timing from the log, the
calibrate -> score round trip, and the scoring rules a real log cannot fool (constructed cases)."""

import gzip
import json
from pathlib import Path

import numpy as np
import pytest

import bdob_gym
from bdob_gym.benchmark import matching, stats
from bdob_gym.cli import main
from bdob_gym.logs import LogError, column_map, load, load_map
from bdob_gym.truth import Contact

FRANKA = Path(bdob_gym.__file__).parent / "data" / "franka_touch"


def one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err and err[-1].startswith("bdob-gym: error:"), err
    return err[-1]


def franka_rows(rows=1000, dt=5e-3, seed=0):
    """A standing 7-joint arm in the franka format: jittered stamps, one touch from 2.0-2.3 s."""
    rng = np.random.default_rng(seed)
    t = np.cumsum(np.r_[0.0, dt + rng.uniform(-1e-3, 1e-3, rows - 1)])
    q = np.tile([0.0, -0.5, 0.0, -2.0, 0.0, 1.6, 0.8], (rows, 1))
    dq = 1e-4 * rng.normal(size=(rows, 7))
    tau = np.tile([0.0, -20.0, 0.0, 15.0, 0.0, 2.0, 0.0], (rows, 1)) + 0.01 * rng.normal(size=(rows, 7))
    ext = 0.05 * rng.normal(size=(rows, 7))
    label = ((t >= 2.0) & (t <= 2.3)).astype(int)
    tau[:, 1] += 5.0 * np.clip((t - 2.0) / 0.05, 0, 1) * (t <= 2.3)  # the push, as the joint sensor sees it
    return t, q, dq, tau, ext, label


def write_franka(path, rows=1000, edit=None):
    t, q, dq, tau, ext, label = franka_rows(rows)
    header = (
        ["index", "time"]
        + [f"tau_J{i}" for i in range(7)]
        + [f"tau_ext{i}" for i in range(7)]
        + [f"q{i}" for i in range(7)]
        + [f"dq{i}" for i in range(7)]
        + ["label"]
    )
    data = np.column_stack([np.arange(1, rows + 1), t, tau, ext, q, dq, label])
    if edit is not None:
        data = edit(data)
    lines = [",".join(header)] + [",".join(repr(float(v)) for v in row) for row in data]
    text = ("\n".join(lines) + "\n").encode()
    if str(path).endswith(".gz"):
        path.write_bytes(gzip.compress(text))
    else:
        path.write_bytes(text)
    return path


# -- adapters and maps -----------------------------------------------------------------------------------
def test_franka_format_reads_the_shipped_set_as_it_is():
    log = load(FRANKA / "a4.csv.gz", bdob_gym.robots.resolve("panda"), cmap=column_map("franka"))
    # the logger repeats 13 rows of this file exactly: dropped and counted
    assert log.time_line.repeats_dropped == 13
    assert log.recording.q.shape == (3161 - 13, 7)
    assert np.all(np.diff(log.recording.t) > 0)
    assert log.tau_vendor is not None and log.contact.any()
    assert 0.0049 < log.period_s < 0.0051


def test_exact_repeats_dropped_conflicting_repeats_refused(tmp_path):
    def repeat(data):
        return np.insert(data, 50, data[49], axis=0)  # the index differs, every read column repeats

    log = load(write_franka(tmp_path / "r.csv.gz", edit=repeat), 7, cmap=column_map("franka"))
    assert log.time_line.repeats_dropped == 1 and len(log.recording) == 1000

    def conflict(data):
        row = data[49].copy()
        row[3] += 1.0  # tau_J1 differs under the same stamp
        return np.insert(data, 50, row, axis=0)

    with pytest.raises(LogError, match=r"row 52 repeats the time stamp of row 51 .* another tau_J1"):
        load(write_franka(tmp_path / "c.csv", edit=conflict), 7, cmap=column_map("franka"))


def test_out_of_order_rows_need_sort_which_counts_them(tmp_path):
    def swap(data):
        data[[100, 101]] = data[[101, 100]]
        data[[200, 201]] = data[[201, 200]]
        return data

    path = write_franka(tmp_path / "o.csv", edit=swap)
    with pytest.raises(LogError, match="does not increase at row 103 .* pass --sort"):
        load(path, 7, cmap=column_map("franka"))
    log = load(path, 7, cmap=column_map("franka"), sort=True)
    assert log.time_line.rows_moved == 2
    ref = load(write_franka(tmp_path / "ref.csv"), 7, cmap=column_map("franka"))
    np.testing.assert_array_equal(log.recording.tau, ref.recording.tau)


def test_column_map_without_header_by_index_with_units_and_signs(tmp_path):
    """The same log written as a vendor might (no header, Unix ms, degrees, an opposite torque sign, ';')
    reads back to the same Recording through a TOML map."""
    ref = load(write_franka(tmp_path / "ref.csv"), 7, cmap=column_map("franka"))
    rec = ref.recording
    t0 = 1.7e12
    data = np.column_stack(
        [t0 + rec.t * 1e3, np.rad2deg(rec.q), np.rad2deg(rec.dq), -rec.tau, ref.contact.astype(float)]
    )
    np.savetxt(tmp_path / "vendor.txt", data, delimiter=";", fmt="%.17g")
    cmap = tmp_path / "vendor.toml"
    cmap.write_text(
        "[file]\ndelimiter = ';'\nheader = false\n"
        "[time]\ncolumn = 0\nunit = 'unix_ms'\n"
        f"[joints]\nq = {list(range(1, 8))}\ndq = {list(range(8, 15))}\ntau = {list(range(15, 22))}\n"
        "q_unit = 'deg'\ndq_unit = 'deg/s'\ntau_sign = -1\n"
        "[labels]\ncontact = 22\n"
    )
    log = load(tmp_path / "vendor.txt", bdob_gym.robots.resolve("panda"), cmap=load_map(cmap))
    # a Unix stamp in ms as float64 resolves np.spacing(1.7e12) ms = 0.24 us; rounded once when written and
    # once by the first stamp's subtraction: two of them
    np.testing.assert_allclose(log.recording.t, rec.t - rec.t[0], rtol=0, atol=2 * np.spacing(t0) * 1e-3)
    np.testing.assert_allclose(log.recording.q, rec.q, rtol=1e-12)
    np.testing.assert_allclose(log.recording.dq, rec.dq, rtol=1e-12)
    np.testing.assert_array_equal(log.recording.tau, rec.tau)
    np.testing.assert_array_equal(log.contact, ref.contact)


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[file]\nheader = false\n[time]\ncolumn = 't'\n[joints]\nq=[0]\ndq=[1]\ntau=[2]", "give its index"),
        ("[time]\ncolumn = 't'\n[joints]\nq='q{i}'\ndq='dq{i}'", "joints.tau is missing"),
        ("[time]\ncolumn = 't'\nunit='min'\n[joints]\nq='q{i}'\ndq='dq{i}'\ntau='t{i}'", "time.unit"),
        ("[tim]\ncolumn = 't'", r"unknown table \[tim\]"),
        ("[time]\ncolumn='t'\n[joints]\nq='q'\ndq='dq{i}'\ntau='t{i}'", "neither a pattern"),
        ("[time]\ncolumn='t'\n[joints]\nq='q{i}'\ndq='dq{i}'\ntau='t{i}'\ntau_sign=2", "tau_sign"),
        ("not = [toml", "not TOML"),
    ],
)
def test_bad_column_maps_are_one_line_naming_the_key(tmp_path, text, match):
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(LogError, match=match) as info:
        load_map(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_degrees_given_as_radians_are_named(tmp_path):
    def degrees(data):
        data[:, 16:23] = np.rad2deg(data[:, 16:23])  # q0..6
        return data

    with pytest.raises(LogError, match="looks like degrees"):
        load(
            write_franka(tmp_path / "d.csv", edit=degrees),
            bdob_gym.robots.resolve("panda"),
            cmap=column_map("franka"),
        )


# -- timing from the log -----------------------------------------------------------------------------------
def test_jittered_200hz_log_is_not_a_fault_and_slow_rates_are_refused(tmp_path, capsys):
    path = write_franka(tmp_path / "j.csv")
    args = ["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--detectors", "bdob,rob"]
    assert main(args) == 0
    out = capsys.readouterr().out
    row = next(line for line in out.splitlines() if line.startswith("bdob |"))
    assert row.split(" | ")[8] == "0.00", row  # no time in fault: dt_max follows the log (2.5 periods)
    # bdob's default k_noise = 100 rad/s cannot run at 55 Hz (dt_max = 45 ms: K dt = 4.5 > pi)
    slow = write_franka(
        tmp_path / "s.csv", edit=lambda d: np.column_stack([d[:, 0], d[:, 1] * 3.6, d[:, 2:]])
    )
    assert (
        main(["score", "--log", str(slow), "--format", "franka", "--robot", "panda", "--detectors", "bdob"])
        == 2
    )
    line = one_error_line(capsys)
    assert "rate 55 Hz" in line and "k_noise" in line


def test_detector_params_and_plugin_names_survive_the_round_trip(tmp_path, capsys):
    path = write_franka(tmp_path / "p.csv")
    plugin = "bdob_gym.detectors.rob:ROB"
    th = tmp_path / "th.json"
    common = ["--log", str(path), "--format", "franka", "--robot", "panda"]
    detectors = ["--detectors", f"bdob,{plugin}", "--detector-param", "bdob.k_noise=80"]
    assert main(["calibrate", *common, *detectors, "--guard-s", "0.2", "--out", str(th)]) == 0
    doc = json.loads(th.read_text())
    assert set(doc["detectors"]) == {"bdob", plugin}
    assert doc["detectors"]["bdob"]["overrides"] == {"k_noise": 80}
    assert doc["detectors"]["bdob"]["params"]["k_noise"] == 80
    out = tmp_path / "s.json"
    assert main(["score", *common, "--thresholds", str(th), "--out", str(out)]) == 0
    scored = json.loads(out.read_text())
    assert [r["detector"] for r in scored["results"]] == ["bdob", plugin]
    assert scored["detectors"]["bdob"]["params"]["k_noise"] == 80
    # score --out is read back as thresholds, and other parameters than the calibrated ones are refused
    assert main(["score", *common, "--thresholds", str(out)]) == 0
    capsys.readouterr()
    assert main(["score", *common, "--thresholds", str(th), "--detector-param", "bdob.k_noise=60"]) == 2
    assert "calibrated with k_noise = 80" in one_error_line(capsys)


def test_calibrate_writes_franka_form_and_states_what_it_supports(tmp_path, capsys):
    th = tmp_path / "th.json"
    log = FRANKA / "a4.csv.gz"
    assert (
        main(["calibrate", "--log", str(log), "--format", "franka", "--robot", "panda", "--out", str(th)])
        == 0
    )
    out = capsys.readouterr().out
    doc = json.loads(th.read_text())
    free_h = doc["calibration"]["free_time_s"] / 3600
    assert doc["calibration"]["false_alarm_bound_per_hour"] == pytest.approx(-np.log(0.05) / free_h)
    assert f"{doc['calibration']['false_alarm_bound_per_hour']:.3g} per hour" in out
    form = doc["franka"]["setCollisionBehavior"]
    assert form["upper_torque_thresholds_nominal"] == pytest.approx(
        doc["detectors"]["vendor_estimate"]["thresholds"], abs=1e-3
    )
    assert all(
        lo <= up
        for lo, up in zip(
            form["lower_torque_thresholds_nominal"], form["upper_torque_thresholds_nominal"], strict=True
        )
    )
    assert "setCollisionBehavior(" in out


def test_calibrate_then_score_on_a_real_log(tmp_path, capsys):
    """The Done-when case: calibrate on the label-free stretches of four real logs, score another one, with
    the commands alone."""
    th = tmp_path / "th.json"
    common = ["--format", "franka", "--robot", "panda"]
    calibration = [str(FRANKA / f"{name}.csv.gz") for name in ("a4", "a6", "b8", "c12")]
    assert main(["calibrate", "--log", *calibration, *common, "--out", str(th)]) == 0
    out = tmp_path / "s.json"
    assert (
        main(
            ["score", "--log", str(FRANKA / "c3.csv.gz"), *common, "--thresholds", str(th), "--out", str(out)]
        )
        == 0
    )
    rows = {r["detector"]: r for r in json.loads(out.read_text())["results"]}
    assert rows["bdob"]["collisions"] == 15
    assert rows["bdob"]["fault_time_s"] == 0.0
    assert rows["bdob"]["detected"] > 0  # not all zeros (the figures themselves: docs/real.md)
    assert {"vendor_estimate", "vendor_estimate@franka_defaults"} <= set(rows)
    table = capsys.readouterr().out
    assert "in fault s" in table and "on alarm s" in table and "collision-free time" in table


# -- rules a real log cannot fool ----------------------------------------------------------------------
T = np.arange(0, 10, 0.005)


def touch(onset, end):
    return Contact("log", "unknown", "unknown", onset, end, np.nan, np.nan, True)


def test_a_fault_alarm_is_never_a_detection():
    alarm = (T >= 2.0) & (T < 2.2)
    fault = alarm.copy()
    m = matching.match(T, alarm, fault, [touch(1.95, 2.4)])
    assert m.detected == (False,) and m.fault_stopped == (True,) and m.fault_stops == 1
    assert m.fault_time_s == pytest.approx(0.2, abs=0.006) and m.alarm_time_s == pytest.approx(0.2, abs=0.006)


def test_a_merged_chattering_rise_detects_nothing():
    # a false alarm at 1.0-1.1 s; it chatters again at 1.3 s, inside a collision's window but merged
    alarm = ((T >= 1.0) & (T < 1.1)) | ((T >= 1.3) & (T < 1.35))
    m = matching.match(T, alarm, np.zeros_like(alarm), [touch(1.25, 1.6)])
    assert m.detected == (False,) and m.false_alarms == 1


def test_successive_touches_each_detect_after_the_alarm_fell():
    # two touches 0.35 s apart; the alarm follows each (a replayed log is not stopped at the first)
    alarm = ((T >= 1.02) & (T < 1.5)) | ((T >= 1.87) & (T < 2.3))
    m = matching.match(T, alarm, np.zeros_like(alarm), [touch(1.0, 1.5), touch(1.85, 2.3)])
    assert m.detected == (True, True) and m.false_alarms == 0


def test_label_tolerance_credits_an_alarm_that_beats_a_late_label():
    alarm = (T >= 0.97) & (T < 1.4)
    contacts = [touch(1.0, 1.4)]
    strict = matching.match(T, alarm, np.zeros_like(alarm), contacts)
    assert strict.detected == (False,) and strict.false_alarms == 1 and strict.masked == (True,)
    lenient = matching.match(T, alarm, np.zeros_like(alarm), contacts, tolerance_s=0.05)
    assert lenient.detected == (True,) and lenient.false_alarms == 0
    assert lenient.delay_ms[0] == pytest.approx(-30, abs=1e-6)


def test_an_all_fault_result_is_an_error_not_zeros(tmp_path, capsys):
    path = write_franka(tmp_path / "f.csv")
    args = ["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--detectors", "bdob"]
    # dt_max below the log's period: every step is a fault, at calibration ...
    assert main([*args, "--detector-param", "bdob.dt_max=0.001"]) == 2
    assert "every calibration sample is a fault" in one_error_line(capsys)
    # ... and at scoring, with thresholds from elsewhere
    th = tmp_path / "th.json"
    th.write_text(json.dumps({"bdob": [1.0] * 7}))
    assert main([*args, "--thresholds", str(th), "--detector-param", "bdob.dt_max=0.001"]) == 2
    assert "are in fault; nothing was scored" in one_error_line(capsys)


def test_an_all_zero_result_is_an_error(tmp_path, capsys):
    path = write_franka(tmp_path / "z.csv")
    th = tmp_path / "th.json"
    th.write_text(json.dumps({"rob": [1e4] * 7}))
    assert (
        main(["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--thresholds", str(th)])
        == 2
    )
    assert "no detector raised a single alarm" in one_error_line(capsys)


def test_a_log_without_labels_and_thresholds_is_refused(tmp_path, capsys):
    path = write_franka(tmp_path / "n.csv", edit=lambda d: np.column_stack([d[:, :-1], 0 * d[:, -1]]))
    assert (
        main(["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--detectors", "rob"])
        == 2
    )
    assert "no contact labels" in one_error_line(capsys) or "no collision-free" in one_error_line(capsys)


def test_vendor_estimate_rows_threshold_the_robots_estimate(tmp_path):
    from bdob_gym.logs import VendorEstimate
    from bdob_gym.logs.scoring import score

    log = load(write_franka(tmp_path / "v.csv"), 7, cmap=column_map("franka"))
    vendor = log.tau_vendor.copy()
    # the vendor's estimate sees the touch on joint 3, above Franka's 18 N m
    vendor[(log.recording.t >= 2.05) & (log.recording.t < 2.2), 2] = 25.0
    log = type(log)(**{**log.__dict__, "tau_vendor": vendor})
    row = score(VendorEstimate.franka_defaults(7), log)
    assert row["detected"] == 1 and row["delay_ms_median"] == pytest.approx(
        1e3 * (log.recording.t[log.recording.t >= 2.05][0] - log.recording.t[log.contact][0]), abs=1e-6
    )


# -- intervals ---------------------------------------------------------------------------------------------
def test_garwood_interval_matches_its_closed_form():
    # k = 0: [0, -ln(a/2)] / T (chi2 with 2 dof is exponential); one-sided bound -ln(0.05) = 3.0
    low, high = stats.garwood(0, 2.0)
    assert low == 0 and high == pytest.approx(-np.log(0.025) / 2.0, rel=1e-12)
    assert stats.rate_upper_bound(0, 1.0) == pytest.approx(-np.log(0.05), rel=1e-12)
    # k = 1: the lower end solves P(N >= 1 | mu) = a/2, i.e. mu = -ln(1 - a/2)
    low, _ = stats.garwood(1, 1.0)
    assert low == pytest.approx(-np.log(1 - 0.025), rel=1e-9)
    lo, hi = stats.clopper_pearson(0, 10)
    assert lo == 0 and hi == pytest.approx(1 - 0.025 ** (1 / 10), rel=1e-9)


# -- the real suite ----------------------------------------------------------------------------------------
def test_real_suite_scores_each_file_once_with_others_calibration(tmp_path, monkeypatch):
    from dataclasses import replace

    from bdob_gym.benchmark import real

    suite = replace(real.REAL_V0, files=("a4", "a6", "b8"), robots=("franka_panda",))
    seen = []
    choose = real._choose_u

    def spy(robot, calibration):
        seen.append({log.path.name for log in calibration})
        return choose(robot, calibration)

    monkeypatch.setattr(real, "_choose_u", spy)
    rows = real.run(suite, ["rob"], tmp_path, progress=False)
    names = [r["detector"] for r in rows]
    assert names == ["rob", "vendor_estimate", "vendor_estimate@franka_defaults", real.CHOSEN]
    assert all(r["collisions"] == 45 for r in rows)  # 15 touches per file, each file scored once
    # the U of each fold is chosen on the other files only
    assert seen == [{"a6.csv.gz", "b8.csv.gz"}, {"a4.csv.gz", "b8.csv.gz"}, {"a4.csv.gz", "a6.csv.gz"}]
    text = (tmp_path / "real.md").read_text()
    assert "Collision-free time scored" in text and "| rob | " in text
    assert json.loads((tmp_path / "real.json").read_text())["suite"] == "real-v0"


def test_a_collision_at_the_first_row_is_scored(tmp_path, capsys):
    """A log that starts inside a touch (its label is on at t = 0) is scored, not a crash."""
    calib = write_franka(tmp_path / "free.csv")
    th = tmp_path / "th.json"
    common = ["--format", "franka", "--robot", "panda", "--detectors", "rob,bdob"]
    assert main(["calibrate", "--log", str(calib), *common, "--out", str(th)]) == 0

    def early(data):
        data[:60, -1] = 1.0  # labelled from the first row to 0.3 s
        data[:60, 3] += 5.0  # and the joint sensor sees it
        return data

    log = write_franka(tmp_path / "early.csv", edit=early)
    out = tmp_path / "s.json"
    assert main(["score", "--log", str(log), *common, "--thresholds", str(th), "--out", str(out)]) == 0
    rows = json.loads(out.read_text())["results"]
    assert all(r["collisions"] == 2 for r in rows)


# -- long logs ---------------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["rob", "bdob", "torque_threshold", "energy"])
def test_a_long_log_is_evaluated_in_blocks_with_the_same_numbers(name, monkeypatch):
    """Above STREAM_ROWS a log is evaluated online in blocks of nominal terms (bounded memory); the numbers
    equal the one-batch evaluation, and no batch of terms spans more than a block."""
    from bdob_gym import robots
    from bdob_gym.logs import scoring
    from bdob_gym.nominal import NominalModel

    log = load(FRANKA / "a4.csv.gz", robots.resolve("panda"), cmap=column_map("franka"))
    det = scoring.make_for_log(name, robots.resolve("panda"), log.period_s)
    cals, _ = scoring.calibrate_logs([name], robots.resolve("panda"), [log])
    det.stop = type(det.stop)(thresholds=cals[0].thresholds)
    whole = det.evaluate(log.recording)
    batches = []
    original = NominalModel.terms_batch

    def spy(self, q, dq):
        batches.append(len(q))
        return original(self, q, dq)

    monkeypatch.setattr(NominalModel, "terms_batch", spy)
    monkeypatch.setattr(scoring, "STREAM_ROWS", 1000)
    monkeypatch.setattr(scoring, "BLOCK_ROWS", 700)
    streamed = scoring.evaluate(det, log.recording)
    assert not det.needs_terms or (batches and max(batches) <= 700)
    assert list(streamed.fault) == list(whole.fault)
    np.testing.assert_array_equal(streamed.alarm, whole.alarm)
    np.testing.assert_allclose(streamed.signal, whole.signal, rtol=0, atol=1e-9)


# -- score leftovers: encodings, duplicate columns, bad flags, a missing --out folder ---------------------
def test_encodings_name_the_file(tmp_path):
    good = write_franka(tmp_path / "g.csv")
    text = good.read_bytes()
    (tmp_path / "bom.csv").write_bytes(b"\xef\xbb\xbf" + text)  # a byte-order mark is fine
    assert len(load(tmp_path / "bom.csv", 7, cmap=column_map("franka")).recording) == 1000
    (tmp_path / "latin.csv").write_bytes(text.replace(b"label", b"lab\xe9l", 1))
    with pytest.raises(LogError, match=r"latin\.csv: not UTF-8 text \(byte \d+, line 1\)"):
        load(tmp_path / "latin.csv", 7, cmap=column_map("franka"))
    (tmp_path / "broken.csv.gz").write_bytes(gzip.compress(text)[:200])
    with pytest.raises(LogError, match=r"broken\.csv\.gz: a damaged gzip file"):
        load(tmp_path / "broken.csv.gz", 7, cmap=column_map("franka"))


def test_a_duplicated_column_name_is_refused(tmp_path):
    path = write_franka(tmp_path / "d.csv")
    lines = path.read_text().splitlines()
    lines[0] = lines[0].replace("index,", "tau_J0,", 1)  # two columns called tau_J0
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(LogError, match="column name 'tau_J0' appears 2 times"):
        load(path, 7, cmap=column_map("franka"))


@pytest.mark.parametrize("value", ["nan", "-1", "0", "inf"])
def test_max_gap_must_be_a_positive_finite_number(tmp_path, capsys, value):
    path = write_franka(tmp_path / "g.csv")
    args = ["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--max-gap-s", value]
    assert main(args) == 2
    assert "--max-gap-s must lie in" in one_error_line(capsys)


def test_out_into_a_missing_folder_is_refused_before_scoring(tmp_path, capsys, monkeypatch):
    path = write_franka(tmp_path / "g.csv")

    def never(*args, **kwargs):
        raise AssertionError("scored although --out could not be written")

    monkeypatch.setattr("bdob_gym.logs.scoring.score", never)
    out = tmp_path / "missing" / "s.json"
    assert (
        main(["score", "--log", str(path), "--format", "franka", "--robot", "panda", "--out", str(out)]) == 2
    )
    line = one_error_line(capsys)
    assert "folder" in line and "missing" in line and "does not exist" in line
