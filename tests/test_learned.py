"""Learned detectors: dataset splits (no leakage) and format, fit and load, online = offline, fail-safe, and
the one-line message without torch."""

import dataclasses
import hashlib
import json
import subprocess
import sys

import numpy as np
import pytest

from bdob_gym import benchmark, detectors, robots
from bdob_gym.detectors import Recording, StopRule
from bdob_gym.learn import HELDOUT_ROBOTS, dataset, features, models
from bdob_gym.learn.detectors import LearnedAE, LearnedCNN, LearnedParams
from bdob_gym.learn.models import AeConfig, CnnConfig, Model
from bdob_gym.nominal import NominalModel
from bdob_gym.simulation import ArmSimulation
from bdob_gym.simulation.sensors import FaultSpec, preset
from tests.helpers import paper_cycle, record

TINY = dataset.SplitSpec("quick", "train", robots=("planar2",), free_s=1.0)


# -- splits ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("suite_name", ["standard-v1", "quick"])
def test_train_and_val_never_share_a_robot_or_an_episode_with_the_benchmark(suite_name):
    suite = benchmark.make(suite_name)
    every = list(suite.tests) + [s for group in suite.calibration().values() for s in group]
    plants, seeds, keys = {s.plant_seed for s in every}, {s.seed for s in every}, {s.key for s in every}
    split = {name: dataset.scenarios(dataset.SplitSpec(suite_name, name)) for name in dataset.SPLITS}
    for name in ("train", "val"):
        chosen = split[name]
        assert chosen
        assert not {s.plant_seed for s in chosen} & plants  # no tested (or validated) physical robot
        assert not {s.seed for s in chosen} & seeds  # no benchmark episode
        assert not {s.key for s in chosen} & keys
        assert not {s.robot for s in chosen} & set(HELDOUT_ROBOTS)
        assert (
            dataset.check_disjoint(dataset.SplitSpec(suite_name, name), chosen)[
                "plant_seeds_shared_with_suite"
            ]
            == 0
        )
    assert not {s.plant_seed for s in split["train"]} & {s.plant_seed for s in split["val"]}
    assert not {s.seed for s in split["train"]} & {s.seed for s in split["val"]}
    tests = [s for s in suite.tests if s.split == "test"]
    assert sorted(s.key for s in split["test"] + split["heldout"]) == sorted(s.key for s in tests)
    assert all(s.robot in HELDOUT_ROBOTS for s in split["heldout"])
    assert not any(s.robot in HELDOUT_ROBOTS for s in split["test"])


def test_standard_v1_train_split_has_the_suite_grid_on_fresh_robots():
    chosen = dataset.scenarios(dataset.SplitSpec("standard-v1", "train"))
    assert {s.robot for s in chosen} == {"planar2", "keti7", "panda", "iiwa"}
    assert {(s.model_error, s.sensors) for s in chosen} == {
        (e, se) for e in benchmark.suites.V1_ERRORS for se in benchmark.suites.V1_SENSORS
    }
    assert {s.contacts for s in chosen} == {"transient", "quasi_static", "mixed", "off"}
    assert max(s.duration_s for s in chosen if s.contacts == "off") == 30.0
    assert dataset.scenarios(dataset.SplitSpec("standard-v1", "train")) == chosen  # deterministic


def test_a_leak_is_refused(monkeypatch, tmp_path):
    test_scenario = benchmark.make("quick").tests[0]
    monkeypatch.setattr(dataset, "_learning_plans", lambda spec: {"train": [test_scenario], "val": []})
    with pytest.raises(ValueError, match="not disjoint"):
        dataset.write(dataset.SplitSpec("quick", "train"), tmp_path, progress=False)


def test_bad_split_options_are_named():
    with pytest.raises(ValueError, match="split must be one of"):
        dataset.SplitSpec("quick", "training")
    with pytest.raises(ValueError, match="unknown suite"):
        dataset.SplitSpec("nope", "train")
    with pytest.raises(ValueError, match="physical_robots"):
        dataset.SplitSpec("quick", "train", physical_robots=0)


# -- the dataset -------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    out = tmp_path_factory.mktemp("data")
    card = dataset.write(TINY, out, progress=False, command="test")
    return out, card


def test_dataset_format_card_and_labels(tiny):
    out, card = tiny
    assert card["suite"] == "quick" and card["split"] == "train" and card["command"] == "test"
    assert card["robots"] == ["planar2"] and card["counts"]["episodes"] == 3 == len(dataset.shard_paths(out))
    assert card["disjoint"]["episode_seeds_shared_with_suite"] == 0
    assert json.loads((out / "card.json").read_text()) == card
    total = 0
    for path in dataset.shard_paths(out):
        d = dataset.read_shard(path)
        T, n = d["q"].shape
        total += T
        assert n == 2 and d["t"].shape == (T,)
        for name in (
            "dq",
            "tau",
            "tau_cmd",
            "G",
            "Cdq",
            "CTdq",
            "friction",
            "p",
            "M_diag",
            "residual",
            "tau_ext",
        ):
            assert d[name].shape == (T, n), name
        assert d["label"].dtype == np.int8 and set(np.unique(d["label"])) <= {0, 1, 2}
        for i, onset in enumerate(d["contact_onset"]):
            inside = (d["t"] >= onset - 1e-9) & (d["t"] <= d["contact_end"][i] + 1e-9)
            assert np.all(d["label"][inside] == (1 if d["contact_collision"][i] else 2))
            assert np.all(d["link_names"][d["link"][inside]] == d["contact_link"][i])
            assert np.max(d["force"][inside]) == pytest.approx(d["contact_peak_force"][i])
        assert np.all(d["label"][d["contact"] < 0] == 0) and np.all(d["force"][d["contact"] < 0] == 0)
        assert np.all(np.abs(d["tau_ext"][d["contact"] < 0]) < 1e-9)  # no force outside the contacts
        if d["meta"]["scenario"]["contacts"] == "off":
            assert not np.any(d["label"]) and len(d["contact_onset"]) == 0
        frame = dataset.to_frame(d)
        assert len(frame) == T and {"q_0", "q_1", "label", "residual_1", "tau_ext_0"} <= set(frame.columns)
    assert total == card["counts"]["samples"]
    assert card["counts"]["collisions"] >= 1


def test_dataset_resumes_without_recording_again(tiny, monkeypatch, tmp_path):
    out, card = tiny
    monkeypatch.setattr(dataset, "record_shard", lambda *a: pytest.fail("recorded a finished shard"))
    (out / "shards" / "00001.npz.tmp123").write_bytes(b"torn")  # a killed write leaves only a temp file
    again = dataset.write(TINY, out, progress=False, command="test")
    assert again["counts"] == card["counts"]
    with pytest.raises(ValueError, match="another dataset"):
        dataset.write(dataset.SplitSpec("quick", "val", robots=("planar2",), free_s=1.0), out, progress=False)


def test_a_missing_shard_is_recorded_on_resume(tiny, tmp_path):
    import shutil

    out, card = tiny
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    (copy / "shards" / "00002.npz").unlink()
    again = dataset.write(TINY, copy, progress=False, command="test")
    assert again["counts"] == card["counts"]
    a, b = (dataset.read_shard(p / "shards" / "00002.npz") for p in (out, copy))
    np.testing.assert_array_equal(a["tau"], b["tau"])  # the simulation is a function of its seeds


# -- models ------------------------------------------------------------------------------------------------
def random_model(kind: str, seed: int = 0) -> Model:
    rng = np.random.default_rng(seed)
    config = CnnConfig() if kind == "learned_cnn" else AeConfig()
    arrays = {name: 0.3 * rng.standard_normal(shape) for name, shape in models._shapes(kind, config).items()}
    return Model(
        kind, config, rng.standard_normal(features.N_FEATURES), 0.5 + rng.random(features.N_FEATURES), arrays
    )


@pytest.fixture(scope="module")
def model_files(tmp_path_factory):
    folder = tmp_path_factory.mktemp("models")
    return {kind: models.save(random_model(kind), folder / f"{kind}.npz") for kind in models.KINDS}


@pytest.fixture(scope="module")
def faulty_planar2():
    """Planar2 on a cycle with realistic noise and sensor faults (NaN among them)."""
    robot = robots.make("planar2")
    sensors = dataclasses.replace(preset("realistic"), faults=FaultSpec(rate_per_s=5.0))
    sim = ArmSimulation(robot, model_error="paper_sim", sensors=sensors, trajectory=paper_cycle(robot))
    rec = record(sim, 2000, seed=2)[0]
    assert not np.all(np.isfinite(np.hstack([rec.q, rec.dq, rec.tau])))  # the schedule put NaNs in
    return rec


def _online(det, rec: Recording) -> np.ndarray:
    out = [det.reset(rec.t[0], rec.q[0], rec.dq[0], rec.tau[0]).signal]
    for k in range(1, len(rec)):
        out.append(det.update(rec.t[k], rec.q[k], rec.dq[k], rec.tau[k], rec.tau_cmd[k]).signal)
    return np.array(out)


@pytest.mark.parametrize("cls", [LearnedCNN, LearnedAE])
def test_online_equals_offline(cls, model_files, faulty_planar2):
    rec = faulty_planar2
    det = cls(robots.make("planar2"), LearnedParams(model=str(model_files[cls.kind])))
    off = det.evaluate(rec)
    on = _online(det, rec)
    assert on.shape == off.signal.shape == (len(rec), det.channels)
    both = np.isfinite(on) & np.isfinite(off.signal)
    assert np.array_equal(np.isfinite(on), np.isfinite(off.signal))
    assert both.mean() > 0.9
    assert np.max(np.abs(on[both] - off.signal[both])) <= 1e-9


@pytest.mark.parametrize("cls", [LearnedCNN, LearnedAE])
def test_the_detector_contract_holds(cls, model_files):
    from bdob_gym.detectors import check_detector

    report = check_detector(cls(robots.make("panda"), LearnedParams(model=str(model_files[cls.kind]))))
    assert report.passed, report


def test_shared_weights_run_on_any_number_of_joints(model_files):
    for name in ("planar2", "ur5e", "panda"):
        robot = robots.make(name)
        sim = ArmSimulation(robot, trajectory=paper_cycle(robot))
        rec = record(sim, 100)[0]
        for cls in (LearnedCNN, LearnedAE):
            det = cls(robot, LearnedParams(model=str(model_files[cls.kind])))
            signal = det.evaluate(rec).signal
            assert signal.shape == (101, 1 if cls is LearnedCNN else robot.dof)
            assert np.all(np.isfinite(signal)) and np.all(signal >= 0)


@pytest.mark.parametrize("cls", [LearnedCNN, LearnedAE])
def test_bad_input_fails_safe(cls, model_files):
    robot = robots.make("planar2")
    nominal = NominalModel(robot)
    det = cls(robot, LearnedParams(model=str(model_files[cls.kind])), nominal=nominal)
    det.stop = StopRule(thresholds=np.full(det.channels, 1e9))
    q, dq = robot.home, np.zeros(2)
    tau = nominal.terms(q, dq).G
    assert det.reset(0.0, q, dq, tau).fault is None
    cases = {
        "not finite": (q, np.array([np.nan, 0.0]), tau),
        "not finite (inf)": (q, dq, np.array([np.inf, 0.0])),
        "shape": (np.zeros(3), dq, tau),
        "implausible": (q, np.array([1e6, 0.0]), tau),
    }
    t = 0.0
    for _, (qq, dd, tt) in cases.items():
        t += 1e-3
        out = det.update(t, qq, dd, tt)
        assert out.alarm and out.fault and out.level == 2 and np.all(np.isnan(out.signal))
        t += 1e-3
        out = det.update(t, q, dq, tau)  # the next valid sample restarts, flagged as warm-up
        assert out.alarm and out.fault.startswith("warm-up after")
    assert det.update(t + 1e-3, q, dq, tau, np.array([1j, 0])).fault == "tau_cmd is complex"
    for k in range(1, 400):
        out = det.update(t + 1e-3 + k * 1e-3, q, dq, tau)
    assert out.fault is None and not out.alarm and np.all(np.isfinite(out.signal))


def test_model_files_round_trip_and_wrong_files_are_named(model_files, tmp_path):
    for kind, path in model_files.items():
        loaded = models.load(path)
        original = random_model(kind)
        assert loaded.kind == kind and loaded.config == original.config
        for name, array in original.arrays.items():
            np.testing.assert_array_equal(loaded.arrays[name], array)
        again = models.save(loaded, tmp_path / f"again-{kind}.npz")
        assert again.read_bytes() == path.read_bytes()  # byte for byte: fixed zip time stamps
    with pytest.raises(ValueError, match="holds a learned_ae model, not learned_cnn"):
        LearnedCNN(robots.make("planar2"), LearnedParams(model=str(model_files["learned_ae"])))
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="not a learned-detector model file") as info:
        LearnedCNN(robots.make("planar2"), LearnedParams(model=str(junk)))
    assert "\n" not in str(info.value)
    with pytest.raises(ValueError, match="model 'nope.npz' is not a file"):
        LearnedParams(model="nope.npz")


# -- registry, shipped weights, no torch -------------------------------------------------------------------
def test_registered_with_shipped_weights_but_not_in_the_default_set():
    from bdob_gym.detectors.registry import BUILTIN

    assert {"learned_cnn", "learned_ae"} <= set(detectors.names())
    assert not {"learned_cnn", "learned_ae"} & set(BUILTIN)
    for name, cls in (("learned_cnn", LearnedCNN), ("learned_ae", LearnedAE)):
        det = detectors.make(name, "panda")
        assert isinstance(det, cls) and models.shipped_path(name).stat().st_size <= 5_000_000


def test_inference_never_imports_torch():
    code = (
        "import sys; from bdob_gym import detectors; import numpy as np; "
        "d = detectors.make('learned_cnn', 'planar2'); d.reset(0.0, np.zeros(2), np.zeros(2), np.zeros(2)); "
        "detectors.make('learned_ae', 'planar2'); "
        "import bdob_gym.learn.cli, bdob_gym.learn.dataset; print('torch' in sys.modules)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert result.stdout.strip() == "False"


def test_without_torch_fit_says_which_extra_in_one_line(monkeypatch, tiny, tmp_path, capsys):
    from bdob_gym.learn import cli, train

    monkeypatch.setitem(sys.modules, "torch", None)  # import torch now raises ImportError
    with pytest.raises(ValueError, match=r"pip install 'bdob-gym\[learn\]'"):
        train.fit_cnn([tiny[0]], tmp_path / "m.npz")
    assert cli.main(["fit", "learned_ae", "--data", str(tiny[0]), "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "learn" in err and "torch" in err
    det = detectors.make("learned_cnn", "planar2")  # inference needs no torch
    assert det.channels == 1


def test_cli_dataset_and_its_errors(tmp_path, capsys):
    from bdob_gym.learn import cli

    argv = [
        "dataset",
        "--suite",
        "smoke",
        "--split",
        "train",
        "--limit",
        "1",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert cli.main(argv) == 0
    card = dataset.read_card(tmp_path)
    assert card["command"] == "bdob-gym " + " ".join(argv) and card["counts"]["episodes"] == 1
    assert cli.main(["dataset", "--suite", "nope", "--split", "train", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "unknown suite 'nope'" in err and err.count("\n") == 1


# -- training ----------------------------------------------------------------------------------------------
def test_fit_load_round_trip_is_reproducible_and_matches_torch(tiny, tmp_path):
    torch = pytest.importorskip("torch")
    from bdob_gym.learn import train

    folder = tiny[0]
    a = train.fit_cnn([folder], tmp_path / "a.npz", steps=12, batch=4, eval_every=6, progress=False)
    train.fit_cnn([folder], tmp_path / "b.npz", steps=12, batch=4, eval_every=6, progress=False)
    assert (
        hashlib.sha256((tmp_path / "a.npz").read_bytes()).digest()
        == hashlib.sha256((tmp_path / "b.npz").read_bytes()).digest()
    )
    loaded = models.load(tmp_path / "a.npz")
    assert loaded.kind == "learned_cnn" and loaded.meta["trained_on"][0]["split"] == "train"
    for name, array in a.arrays.items():
        np.testing.assert_array_equal(loaded.arrays[name], array)
    # the numpy forward pass is the torch module's
    series = train.load_series([folder])[0]
    x = features.standardise(series.x[:300], a.mean, 1.0 / a.std)
    net = train._cnn_module(torch, a.config)
    convs = [m for m in net if hasattr(m, "weight")]
    with torch.no_grad():
        for layer, conv in enumerate(convs[:-1]):
            conv.weight.copy_(torch.from_numpy(a.arrays[f"conv{layer}_w"]))
            conv.bias.copy_(torch.from_numpy(a.arrays[f"conv{layer}_b"]))
        convs[-1].weight.copy_(torch.from_numpy(a.arrays["head_w"]).reshape(1, -1, 1))
        convs[-1].bias.copy_(torch.from_numpy(a.arrays["head_b"]))
        padded = torch.from_numpy(models.pad_history(x, a.history)[None].astype(np.float32))
        logits = train._cnn_logits(torch, net, padded).numpy()[0]
    np.testing.assert_allclose(np.max(models.cnn_logits(a, x), axis=1), logits, atol=1e-4)
    ae = train.fit_ae([folder], tmp_path / "ae.npz", steps=12, batch=16, eval_every=6, progress=False)
    assert ae.meta["collision_free_only"] and models.load(tmp_path / "ae.npz").kind == "learned_ae"
    shard = dataset.read_shard(dataset.shard_paths(folder)[0])
    rec = Recording(*(shard[k] for k in ("t", "q", "dq", "tau", "tau_cmd")))
    for cls, path in ((LearnedCNN, "a.npz"), (LearnedAE, "ae.npz")):
        det = cls(robots.make("planar2"), LearnedParams(model=str(tmp_path / path)))
        assert np.all(np.isfinite(det.evaluate(rec).signal))


def test_the_autoencoder_never_reads_a_label(tiny, monkeypatch):
    from bdob_gym.learn import train

    read = dataset.read_shard

    def no_labels(path):
        data = read(path)
        assert data["meta"]["scenario"]["contacts"] == "off", "read an episode with contacts"
        return {k: v for k, v in data.items() if k not in ("label", "contact", "link", "force", "tau_ext")}

    monkeypatch.setattr(dataset, "read_shard", no_labels)
    series = train.load_series([tiny[0]], labelled=False, collision_free_only=True)
    assert len(series) == 1 and series[0].target is None  # only the contacts-off episode
