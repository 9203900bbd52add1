"""Hardening of the learned detectors' files where they enter: dataset folders and shards given to ``fit``
(only the shards the card lists, of the card's split, readable, of the expected arrays and shapes, finite,
all before a training step), ``--steps``, learned-model files (header keys, ``dt``, array headers read
before their data, empty or malformed zips) and the run-time warning of ``evaluate`` on an SB3 zip that
``train`` did not write into a run folder. Every file here is small and constructed."""

import io
import json
import logging
import math
import tracemalloc
import zipfile

import numpy as np
import pytest

from bdob_gym.learn import cli, dataset, features, models, train
from bdob_gym.learn.models import CnnConfig, Model

T, N = 400, 2


# -- constructed datasets ----------------------------------------------------------------------------------
def shard_arrays(split: str = "train", seed: int = 1, samples: int = T) -> dict:
    """The arrays of a shard of planar2 (values arbitrary, the form `dataset.record_shard` writes)."""
    rng = np.random.default_rng(seed)

    def sig():
        return 0.01 * rng.standard_normal((samples, N))

    label = np.zeros(samples, dtype=np.int8)
    contact = np.full(samples, -1, dtype=np.int16)
    label[200:250], contact[200:250] = 1, 0
    force = np.zeros(samples)
    force[200:250] = 10.0
    scenario = {
        "robot": "planar2", "task": "hold", "speed": "normal", "model_error": "paper_sim",
        "sensors": "realistic", "contacts": "transient", "duration_s": samples / 1000, "seed": seed,
        "plant_seed": 7, "split": split,
    }  # fmt: skip
    meta = {
        "scenario": scenario,
        "key": f"planar2|{split}|{seed}",
        "robot": "planar2",
        "dof": N,
        "joint_names": ["joint1", "joint2"],
        "samples": samples,
        "seconds": (samples - 1) / 1000,
        "collisions": 1,
        "intended_contacts": 0,
        "samples_by_label": {"none": samples - 50, "collision": 50, "intended contact": 0},
    }
    arrays = {name: sig() for name in ("q", "dq", "tau", "tau_cmd", "G", "Cdq", "CTdq", "friction", "p")}
    arrays.update(
        t=np.arange(samples) * 1e-3,
        M_diag=1.0 + sig() ** 2,
        potential=np.zeros(samples),
        residual=sig(),
        detector_fault=np.zeros(samples, dtype=bool),
        tau_ext=np.zeros((samples, N)),
        sensor_fault=np.zeros(samples, dtype=bool),
        label=label,
        contact=contact,
        link=contact.copy(),
        force=force,
        link_names=np.array(["link1"]),
        contact_kind=np.array(["transient"]),
        contact_region=np.array(["arm"]),
        contact_link=np.array(["link1"]),
        contact_intended_link=np.array(["link1"]),
        contact_onset=np.array([0.2]),
        contact_end=np.array([0.25]),
        contact_peak_force=np.array([10.0]),
        contact_limit=np.array([140.0]),
        contact_collision=np.array([True]),
        contact_observable=np.array([True]),
        meta=np.array(json.dumps(meta, sort_keys=True)),
    )
    return arrays


def write_shard(path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as f:
        np.savez_compressed(f, **arrays)


def write_dataset(folder, split: str = "train", seeds=(1, 2), samples=(T, T + 50)) -> None:
    """A dataset folder of ``len(seeds)`` shards and its card."""
    for i, (seed, length) in enumerate(zip(seeds, samples, strict=True)):
        write_shard(folder / "shards" / f"{i:05d}.npz", shard_arrays(split, seed, length))
    card = {
        "format": dataset.FORMAT,
        "version": dataset.FORMAT_VERSION,
        "suite": "quick",
        "suite_version": "2",
        "split": split,
        "robots": ["planar2"],
        "plant_seeds": [7],
        "episode_seeds": list(seeds),
        "counts": {"episodes": len(seeds), "samples": sum(samples)},
        "shards": [f"shards/{i:05d}.npz" for i in range(len(seeds))],
    }
    (folder / "card.json").write_text(json.dumps(card, indent=1))


@pytest.fixture
def data(tmp_path):
    folder = tmp_path / "train"
    write_dataset(folder)
    return folder


@pytest.fixture
def warnings_seen(caplog, monkeypatch):
    """The warnings of ``bdob_gym`` loggers (the command line turns their propagation off)."""
    monkeypatch.setattr(logging.getLogger("bdob_gym"), "propagate", True)
    caplog.set_level(logging.WARNING)
    return caplog


def one_line(exc_info) -> str:
    text = str(exc_info.value)
    assert "\n" not in text and isinstance(exc_info.value, ValueError), text
    return text


def test_listed_shards_are_the_only_ones_read(data, warnings_seen):
    assert sorted(len(s.x) for s in train.load_series([data])) == [T, T + 50]
    # a val shard copied in beside the listed ones is not read (it would leak validation data in)
    stray = data / "shards" / "00099.npz"
    write_shard(stray, shard_arrays("val", seed=9, samples=T + 7))
    series = train.load_series([data])
    assert sorted(len(s.x) for s in series) == [T, T + 50]
    text = " ".join(r.getMessage() for r in warnings_seen.records)
    assert str(stray) in text and "card.json" in text and "ignored" in text


def test_a_shard_of_another_split_in_the_card_is_refused(data):
    bad = data / "shards" / "00001.npz"
    write_shard(bad, shard_arrays("val", seed=2, samples=T + 50))  # a val shard copied over a listed one
    with pytest.raises(ValueError) as info:
        train.load_series([data])
    text = one_line(info)
    assert str(bad) in text and "val" in text and "train" in text


def test_fit_refuses_a_val_dataset_as_training_data(tmp_path, capsys):
    val = tmp_path / "val"
    write_dataset(val, split="val", seeds=(11, 12))
    out = tmp_path / "m.npz"
    argv = ["fit", "learned_cnn", "--data", str(val), "--out", str(out), "--steps", "1", "--quiet"]
    assert cli.main(argv) == 2 and not out.exists()
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and str(val) in err and "val" in err


def test_a_folder_without_a_card_is_refused(data):
    (data / "card.json").unlink()
    with pytest.raises(ValueError) as info:
        train.load_series([data])
    text = one_line(info)
    assert str(data) in text and "card.json" in text


def test_steps_must_be_at_least_one(data, tmp_path, capsys):
    out = tmp_path / "m.npz"
    argv = ["fit", "learned_cnn", "--data", str(data), "--out", str(out), "--steps", "0", "--quiet"]
    assert cli.main(argv) == 2 and not out.exists()  # no untrained model saved
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "--steps" in err
    for fit in (train.fit_cnn, train.fit_ae):
        with pytest.raises(ValueError, match="steps"):
            fit([data], out, steps=0, progress=False)
    assert not out.exists()


def _flip_a_byte_of(path, member: str) -> None:
    """Flip one byte in the middle of ``member``'s compressed data."""
    with zipfile.ZipFile(path) as archive:
        info = archive.getinfo(member)
    raw = bytearray(path.read_bytes())
    local = info.header_offset
    name_len, extra_len = (
        int.from_bytes(raw[local + 26 : local + 28], "little"),
        int.from_bytes(raw[local + 28 : local + 30], "little"),
    )
    raw[local + 30 + name_len + extra_len + info.compress_size // 2] ^= 0x5A
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("damage", ["truncated", "empty", "bit-flipped"])
def test_a_damaged_shard_is_named_in_one_line(data, damage, capsys, tmp_path):
    bad = data / "shards" / "00001.npz"
    if damage == "truncated":
        bad.write_bytes(bad.read_bytes()[: bad.stat().st_size // 2])
    elif damage == "empty":
        bad.write_bytes(b"")
    else:
        _flip_a_byte_of(bad, "tau.npy")
    with pytest.raises(ValueError) as info:
        train.load_series([data])
    assert str(bad) in one_line(info)
    out = tmp_path / "m.npz"
    assert (
        cli.main(["fit", "learned_cnn", "--data", str(data), "--out", str(out), "--steps", "1", "--quiet"])
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert err.startswith("bdob-gym: error: ") and err.count("\n") == 0 and str(bad) in err


@pytest.mark.parametrize("column", ["tau", "G", "dq", "t", "contact_end"])
def test_a_nan_in_a_shard_is_refused_before_training(data, column, monkeypatch):
    bad = data / "shards" / "00000.npz"
    arrays = shard_arrays("train", seed=1)
    if arrays[column].ndim == 2:
        arrays[column][100, 1] = np.nan  # a row the detector accepts (its residual is finite)
    else:
        arrays[column][0] = np.nan
    write_shard(bad, arrays)
    with pytest.raises(ValueError) as info:
        train.load_series([data])
    text = one_line(info)
    assert str(bad) in text and repr(column) in text
    # and fit stops before its first training step
    monkeypatch.setattr(train, "_cnn_loss", lambda *a: pytest.fail("trained on a shard with a NaN"))
    with pytest.raises(ValueError, match="NaN|finite"):
        train.fit_cnn([data], data.parent / "m.npz", steps=5, progress=False)


# -- model files -------------------------------------------------------------------------------------------
def small_model() -> Model:
    rng = np.random.default_rng(0)
    config = CnnConfig(channels=4, dilations=(1, 2))
    arrays = {
        name: 0.3 * rng.standard_normal(shape)
        for name, shape in models._shapes("learned_cnn", config).items()
    }
    return Model("learned_cnn", config, np.zeros(features.N_FEATURES), np.ones(features.N_FEATURES), arrays)


def npy(value) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.asarray(value), allow_pickle=False)
    return buffer.getvalue()


def members_of(path) -> dict[str, bytes]:
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def write_zip(path, members: dict[str, bytes]):
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, raw in members.items():
            archive.writestr(name, raw)
    return path


def header_of(path) -> dict:
    with np.load(path, allow_pickle=False) as d:
        return json.loads(str(d["header"]))


def with_header(tmp_path, edit, name="edited.npz"):
    """A copy of a small model file whose header is ``edit(header)`` (a value that JSON writes)."""
    good = models.save(small_model(), tmp_path / "good.npz")
    members = members_of(good)
    members["header.npy"] = npy(json.dumps(edit(header_of(good))))
    return write_zip(tmp_path / name, members)


def _drop(key):
    def edit(h):
        h.pop(key)
        return h

    return edit


def _set(key, value):
    def edit(h):
        h[key] = value
        return h

    return edit


def _set_config(key, value):
    def edit(h):
        h["config"][key] = value
        return h

    return edit


@pytest.mark.parametrize(
    "edit, key, field",
    [
        (lambda h: [h], "header", None),  # AttributeError today
        (_drop("config"), "config", None),  # KeyError
        (_drop("rob_gain"), "rob_gain", None),  # KeyError
        (_set("config", [16, 3]), "config", None),  # AttributeError
        (_set_config("channels", "4"), "config", "channels"),  # TypeError
        (_set_config("dilations", 2), "config", "dilations"),  # TypeError
        (_set_config("bogus", 1), "config", "bogus"),  # TypeError
        (_set("kind", None), "kind", None),
        (_set("rob_gain", [50]), "rob_gain", None),  # TypeError
        (_set("meta", "x"), "meta", None),
    ],
)
def test_a_damaged_model_header_is_named_with_its_key(tmp_path, edit, key, field):
    path = with_header(tmp_path, edit)
    with pytest.raises(ValueError) as info:
        models.load(path)
    text = one_line(info)
    assert str(path.resolve()) in text and repr(key) in text and (field is None or field in text)


@pytest.mark.parametrize("dt", [0.0, math.nan, -1e-3, math.inf, "0.001", True])
def test_a_model_dt_must_be_finite_and_positive(tmp_path, dt):
    path = with_header(tmp_path, _set("dt", dt))
    with pytest.raises(ValueError) as info:
        models.load(path)
    text = one_line(info)
    assert str(path.resolve()) in text and "'dt'" in text
    with pytest.raises(ValueError, match="dt"):
        Model(
            "learned_cnn",
            small_model().config,
            small_model().mean,
            small_model().std,
            small_model().arrays,
            dt=0.0,
        )


HUGE = 2**28  # float64 elements: 2 GiB


def huge_npy_header(shape) -> bytes:
    """The first bytes of an .npy file whose header claims ``shape`` float64 (written by hand)."""
    text = "{'descr': '<f8', 'fortran_order': False, 'shape': " + repr(tuple(shape)) + ", }"
    text += " " * ((64 - (10 + len(text) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + len(text).to_bytes(2, "little") + text.encode("latin1")


@pytest.mark.parametrize("what", ["model", "shard"])
def test_an_array_header_claiming_a_huge_shape_is_refused_before_its_data(tmp_path, data, what):
    if what == "model":
        path = models.save(small_model(), tmp_path / "good.npz")
        members = members_of(path)
        members["conv0_w.npy"] = huge_npy_header((HUGE,)) + bytes(4096)
        path = write_zip(tmp_path / "bomb.npz", members)
        name, load = "conv0_w", models.load
    else:
        path = data / "shards" / "00000.npz"
        members = members_of(path)
        members["q.npy"] = huge_npy_header((HUGE // N, N)) + bytes(4096)
        write_zip(path, members)
        name, load = "q", lambda p: train.load_series([data])
    tracemalloc.start()
    try:
        with pytest.raises(ValueError) as info:
            load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    text = one_line(info)
    assert peak < 64 * 2**20, f"{peak / 2**20:.0f} MiB traced"
    assert str(path.resolve() if what == "model" else path) in text and repr(name) in text and "shape" in text


@pytest.mark.parametrize("case", ["empty zip", "header only", "not an npy member", "garbage header"])
def test_an_empty_or_malformed_model_zip_is_named(tmp_path, case):
    good = models.save(small_model(), tmp_path / "good.npz")
    members = members_of(good)
    if case == "empty zip":
        members = {}
    elif case == "header only":
        members = {"header.npy": members["header.npy"]}
    elif case == "not an npy member":
        members["notes.txt"] = b"hello"
    else:
        members["header.npy"] = b"\x93NUMPY\x01\x00\x10\x00{'descr': 3}    \n"
    path = write_zip(tmp_path / "bad.npz", members)
    with pytest.raises(ValueError) as info:
        models.load(path)
    assert str(path.resolve()) in one_line(info)


# -- evaluate on an SB3 zip ---------------------------------------------------------------------------------
def test_evaluate_warns_before_loading_a_zip_train_did_not_write(tmp_path, monkeypatch, warnings_seen):
    pytest.importorskip("torch")
    from types import SimpleNamespace

    from bdob_gym.rl import evaluate
    from bdob_gym.rl import train as rl_train

    loaded = []

    def fake_load(path):  # stands in for SB3's loader, which would run the zip's pickled payload
        loaded.append((path, [r.getMessage() for r in warnings_seen.records]))
        config = SimpleNamespace(torch_threads=1, env_kwargs={}, env_id="x", hold_s=0.0, detector=None)
        return (lambda obs: obs), config, path.parent

    monkeypatch.setattr(rl_train, "load", fake_load)
    config = json.dumps({"env_id": "x"})
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.json").write_text(config)
    for zip_path in (run / "model.zip", run / "best_model.zip", run / "checkpoints" / "model_100_steps.zip"):
        write_zip(zip_path, {"data": b"{}"})
        evaluate.load_saved(zip_path, detector=None)
        assert loaded[-1][1] == [], f"warned about {zip_path}, which train writes"
    elsewhere = tmp_path / "downloads"
    elsewhere.mkdir()
    (elsewhere / "config.json").write_text(config)
    for zip_path in (elsewhere / "policy.zip", run / "policy.zip"):
        write_zip(zip_path, {"data": b"{}"})
        evaluate.load_saved(zip_path, detector=None)
        seen = loaded[-1][1]
        assert len(seen) == 1 and str(zip_path) in seen[0] and "pickle" in seen[0] and "\n" not in seen[0]
        warnings_seen.clear()


def test_an_empty_or_damaged_sb3_zip_is_one_line_naming_it(tmp_path):
    """A zip that is not an SB3 model (no data, or broken JSON) inside a run folder: one line naming it."""
    import zipfile as zf

    pytest.importorskip("stable_baselines3")
    from bdob_gym.rl.train import TrainConfig, load

    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps(TrainConfig(env_id="bdob_gym/PandaReach-v0").to_dict()))
    for name, members in (("empty", {}), ("broken", {"data": "{not json"})):
        path = folder / "model.zip"
        with zf.ZipFile(path, "w") as z:
            for member, text in members.items():
                z.writestr(member, text)
            if not members:
                z.writestr("readme.txt", "")
        with pytest.raises(ValueError, match=r"model\.zip: not a readable ppo model") as info:
            load(path)
        assert "\n" not in str(info.value), name
