"""Training the learned detectors with torch (the ``learn`` extra), reproducibly: every random draw through
seeded generators, ``torch.use_deterministic_algorithms``, one thread; the same data, seed and torch build
give the same weights bit for bit.

- `fit_cnn`: learned_cnn on a labelled dataset (`bdob_gym.learn.dataset`): chunks of ``chunk`` samples of
  every joint of one episode; loss: the class-balanced binary cross-entropy of the arm's logit
  max_i z_i against "a collision is in progress" (Heo et al., RA-L 2019; MAD-CNN, 2023). Samples whose
  label says nothing a detector should act on carry no weight: unobservable collisions (all force into the
  base, or a true torque below the matching floor), the recovery span after a collision
  (`bdob_gym.benchmark.matching.SETTLE_S`, where an alarm is neither detection nor false), and the
  warm-up after a restart.
- `fit_ae`: learned_ae on the collision-free episodes of a dataset only (scenarios with contacts off, as
  calibration uses): it reads the signal columns and never a label (Park et al., IEEE/ASME T-Mech 2022).

The model with the lowest validation loss (evaluated every ``eval_every`` steps, on a validation dataset
if given) is kept.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from bdob_gym.learn import dataset, features, models
from bdob_gym.learn.models import AeConfig, CnnConfig, Model

EXTRA = "learn"
TORCH_HINT = (
    f"training a learned detector needs torch, from the '{EXTRA}' extra: pip install 'bdob-gym[{EXTRA}]'"
)


def require_torch():
    """torch, or a one-line ``ValueError`` naming the extra that provides it."""
    try:
        import torch
    except ImportError:
        raise ValueError(TORCH_HINT) from None
    return torch


@dataclass
class Series:
    """One valid stretch of an episode: raw features (T, n, F); for supervised training ``target`` (T,) 1
    while a collision is in progress, and ``weight`` (T,)."""

    robot: str
    x: np.ndarray
    target: np.ndarray | None = None
    weight: np.ndarray | None = None


def _segments(valid: np.ndarray) -> list[tuple[int, int]]:
    edges = np.diff(np.concatenate([[0], valid.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def _weights(data: dict, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    from bdob_gym.benchmark import matching

    label = data["label"]
    target = (label == 1).astype(float)
    weight = np.ones(len(t))
    for i in range(len(data["contact_onset"])):
        if not data["contact_collision"][i]:
            continue
        end = data["contact_end"][i]
        settle = (t > end) & (t <= end + matching.AFTER_S + matching.SETTLE_S) & (label != 1)
        weight[settle] = 0.0
        if not data["contact_observable"][i]:
            weight[data["contact"] == i] = 0.0
    return target, weight


def load_series(
    folders: Sequence[Path | str],
    *,
    labelled: bool = True,
    collision_free_only: bool = False,
    split: str | None = None,
) -> list[Series]:
    """The valid stretches of the shards the cards of ``folders`` list, with their raw features;
    ``collision_free_only``: only episodes recorded with contacts off, and no label read; ``split``: the
    split every folder must be (None: any).

    Each folder must hold a dataset card; a shard it does not list is not read (`dataset.listed_shards`);
    each listed shard must be the card's episode (`dataset.check_meta`), readable with the arrays and
    shapes expected (`dataset.read_shard`) and finite where it is used (`dataset.check_content`), all
    before a training step: a refusal is one line naming the shard."""
    from bdob_gym.robots import catalogue

    out = []
    for folder in folders:
        card = dataset.read_card(folder)
        paths = dataset.listed_shards(folder, split=split, card=card)
        for index, path in enumerate(paths):
            meta = dataset.shard_meta(path)
            dataset.check_meta(meta, path, card, index)
            if collision_free_only and meta["scenario"]["contacts"] != "off":
                continue  # not even read
            data = dataset.read_shard(path)
            dataset.check_content(data, path, labelled=labelled and not collision_free_only)
            meta = data["meta"]
            try:
                robot = catalogue.make(meta["robot"])
            except ValueError as exc:
                raise dataset.ShardError(f"{path}: its robot is unknown here ({exc})") from None
            if robot.dof != meta["dof"]:
                raise dataset.ShardError(f"{path}: {meta['dof']} joints, but {robot.name} has {robot.dof}")
            inv_torque, inv_speed = features.scales(robot.tau_max, robot.dq_max)
            t, r = data["t"], data["residual"]
            tau_cmd = data["tau_cmd"] if np.any(np.isfinite(data["tau_cmd"])) else None  # NaN: not logged
            # the rows the detector accepts (a NaN in tau_cmd is a fault to it as well)
            valid = np.all(np.isfinite(r), axis=1) & ~data["detector_fault"]
            if tau_cmd is not None:
                valid &= np.all(np.isfinite(tau_cmd), axis=1)
            if labelled and not collision_free_only:
                target, weight = _weights(data, t)
            warm = round(0.06 / 1e-3)  # ROB's 3 / K_R after a restart
            for start, stop in _segments(valid):
                if stop - start < 2:
                    continue
                s = slice(start, stop)
                dt = float(t[start + 1] - t[start])
                x = features.offline(
                    r[s], data["tau"][s], None if tau_cmd is None else tau_cmd[s], data["G"][s],
                    data["Cdq"][s], data["friction"][s], data["dq"][s], dt, inv_torque, inv_speed,
                )  # fmt: skip
                if labelled and not collision_free_only:
                    w = weight[s].copy()
                    if start > 0:
                        w[:warm] = 0.0
                    out.append(Series(meta["robot"], x, target[s], w))
                else:
                    out.append(Series(meta["robot"], x))
    if not out:
        what = "collision-free episodes (contacts off)" if collision_free_only else "samples"
        raise ValueError(f"{', '.join(map(str, folders))}: no {what} to train on")
    return out


def standardisation(series: list[Series]) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation of every feature over all samples and joints."""
    total = sum(s.x.shape[0] * s.x.shape[1] for s in series)
    mean = sum(s.x.sum(axis=(0, 1)) for s in series) / total
    var = sum(((s.x - mean) ** 2).sum(axis=(0, 1)) for s in series) / total
    return mean, np.sqrt(np.maximum(var, 1e-12))


def _setup_torch(seed: int):
    torch = require_torch()
    torch.manual_seed(seed)
    torch.set_num_threads(1)
    torch.use_deterministic_algorithms(True)
    return torch


def _cards(folders: Sequence[Path | str]) -> list[dict]:
    out = []
    for folder in folders:
        card = dataset.read_card(folder)
        out.append({k: card[k] for k in ("suite", "suite_version", "split", "robots", "counts") if k in card})
    return out


def check_run(steps: int, batch: int, lr: float, eval_every: int, chunk: int | None = None) -> None:
    """Refuse training options out of range, before anything is read or trained (``steps`` 0 would save
    an untrained model)."""
    counts = {"steps": steps, "batch": batch, "eval_every": eval_every}
    if chunk is not None:
        counts["chunk"] = chunk
    for name, value in counts.items():
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    if isinstance(lr, bool) or not isinstance(lr, (int, float)) or not (math.isfinite(lr) and lr > 0):
        raise ValueError(f"lr must be a finite number > 0, got {lr!r}")


def check_datasets(data: Sequence[Path | str], val: Sequence[Path | str]) -> None:
    """Refuse training datasets that are not train splits, validation datasets that are not val splits,
    a folder given twice, and training and validation datasets that share an episode or a physical robot
    (each folder's card is read and checked here; its shards when they are loaded)."""
    if not data:
        raise ValueError("no training dataset given (--data)")
    seen: set[Path] = set()
    for folder in [*data, *val]:
        key = Path(folder).resolve()
        if key in seen:
            raise ValueError(
                f"dataset folder {folder} is given twice (--data and --val together): its episodes would "
                "count twice, or be validated on while trained on"
            )
        seen.add(key)
    seeds: dict[str, tuple[set, set]] = {}
    for role, folders, split in (("training", data, "train"), ("validation", val, "val")):
        episodes, plants = set(), set()
        for folder in folders:
            card = dataset.read_card(folder)
            if card["split"] != split:
                raise ValueError(
                    f"{folder} is a {card['split']} dataset (card.json), not a {split} one: {role} data must "
                    f"be a {split} split (bdob-gym dataset --split {split})"
                )
            episodes |= set(card["episode_seeds"])
            plants |= {p for p in card.get("plant_seeds", []) if isinstance(p, int)}
        seeds[role] = (episodes, plants)
    shared_episodes = seeds["training"][0] & seeds["validation"][0]
    shared_plants = seeds["training"][1] & seeds["validation"][1]
    if shared_episodes or shared_plants:
        raise ValueError(
            f"the training and validation datasets share {len(shared_episodes)} episode seed(s) and "
            f"{len(shared_plants)} physical robot(s) (plant seeds): validation data would be trained on"
        )


# -- learned_cnn ------------------------------------------------------------------------------------------
class _Chunks:
    """Batches of chunks: ``batch`` stretches of one arm (the same joint count), ``chunk`` outputs each,
    with the model's history in front; drawn by a seeded generator."""

    def __init__(self, series: list[Series], mean, std, history: int, chunk: int, batch: int) -> None:
        self.history, self.chunk, self.batch = history, chunk, batch
        keep = [s for s in series if len(s.x) >= chunk]
        if not keep:
            raise ValueError(f"no stretch of at least {chunk} valid samples to train on")
        inv = 1.0 / std
        self.x = [
            models.pad_history(features.standardise(s.x, mean, inv), history).astype(np.float32) for s in keep
        ]
        self.target = [s.target.astype(np.float32) for s in keep]
        self.weight = [s.weight.astype(np.float32) for s in keep]
        dofs = sorted({s.x.shape[1] for s in keep})
        self.groups = [[i for i, s in enumerate(keep) if s.x.shape[1] == d] for d in dofs]
        starts = [len(s.x) - chunk + 1 for s in keep]
        self.group_p = np.array([sum(starts[i] for i in g) for g in self.groups], dtype=float)
        self.group_p /= self.group_p.sum()
        self.member_p = [
            np.array([starts[i] for i in g], dtype=float) / sum(starts[i] for i in g) for g in self.groups
        ]
        self.starts = starts

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        g = int(rng.choice(len(self.groups), p=self.group_p))
        members = rng.choice(self.groups[g], size=self.batch, p=self.member_p[g])
        x, y, w = [], [], []
        for i in members.tolist():
            s = int(rng.integers(self.starts[i]))
            x.append(self.x[i][s : s + self.chunk + self.history - 1])
            y.append(self.target[i][s : s + self.chunk])
            w.append(self.weight[i][s : s + self.chunk])
        return np.stack(x), np.stack(y), np.stack(w)

    def positive_weight(self) -> float:
        """Negatives per positive (weighted), at most 20: both classes weigh the same in the loss."""
        pos = sum(float(np.sum(w * y)) for w, y in zip(self.weight, self.target, strict=True))
        neg = sum(float(np.sum(w * (1 - y))) for w, y in zip(self.weight, self.target, strict=True))
        return float(min(20.0, neg / pos)) if pos > 0 else 1.0


def _cnn_module(torch, config: CnnConfig):
    nn = torch.nn
    layers, c_in = [], features.N_FEATURES
    for d in config.dilations:
        layers += [nn.Conv1d(c_in, config.channels, config.kernel, dilation=d), nn.ReLU()]
        c_in = config.channels
    layers.append(nn.Conv1d(config.channels, 1, 1))
    return nn.Sequential(*layers)


def _cnn_logits(torch, net, x):
    """(B, L + history - 1, n, F) -> arm logits (B, L)."""
    B, length, n, F = x.shape
    z = net(x.permute(0, 2, 3, 1).reshape(B * n, F, length))  # (B n, 1, L)
    return z.reshape(B, n, -1).amax(dim=1)


def _cnn_loss(torch, net, batch, pos_weight):
    x, y, w = (torch.from_numpy(a) for a in batch)
    logit = _cnn_logits(torch, net, x)
    loss = torch.nn.functional.binary_cross_entropy_with_logits(
        logit, y, weight=w, pos_weight=torch.tensor(pos_weight, dtype=torch.float32), reduction="sum"
    )
    return loss / torch.clamp(w.sum(), min=1.0)


def _cnn_export(net, config: CnnConfig, mean, std, meta: dict) -> Model:
    arrays = {}
    convs = [m for m in net if hasattr(m, "weight")]
    for layer, conv in enumerate(convs[:-1]):
        arrays[f"conv{layer}_w"] = conv.weight.detach().numpy().astype(np.float64)
        arrays[f"conv{layer}_b"] = conv.bias.detach().numpy().astype(np.float64)
    arrays["head_w"] = convs[-1].weight.detach().numpy().reshape(-1).astype(np.float64)
    arrays["head_b"] = convs[-1].bias.detach().numpy().reshape(1).astype(np.float64)
    return Model("learned_cnn", config, mean, std, arrays, meta=meta)


def fit_cnn(
    data: Sequence[Path | str],
    out: Path | str,
    *,
    val: Sequence[Path | str] = (),
    config: CnnConfig | None = None,
    steps: int = 4000,
    batch: int = 16,
    chunk: int = 256,
    lr: float = 3e-3,
    eval_every: int = 200,
    seed: int = 0,
    progress: bool = True,
) -> Model:
    """Train learned_cnn (``config``: the architecture, default `CnnConfig`) on the datasets ``data``
    (validated on ``val``) and write it to ``out``."""
    config = CnnConfig() if config is None else config
    check_run(steps, batch, lr, eval_every, chunk)
    check_datasets(data, val)
    torch = _setup_torch(seed)
    from tqdm import tqdm

    train_series = load_series(data, split="train")
    val_series = load_series(val, split="val") if val else None  # every shard checked before training
    mean, std = standardisation(train_series)
    chunks = _Chunks(train_series, mean, std, config.history, chunk, batch)
    pos_weight = chunks.positive_weight()
    val_chunks = _Chunks(val_series, mean, std, config.history, chunk, batch) if val else None
    # the validation batches: drawn once, from the validation set or else from the training set
    val_rng = np.random.default_rng(seed + 1)
    val_batches = [(val_chunks or chunks).draw(val_rng) for _ in range(16 if val_chunks else 4)]
    rng = np.random.default_rng(seed)
    net = _cnn_module(torch, config)
    optimiser = torch.optim.Adam(net.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=steps)
    best, best_loss, history = copy.deepcopy(net.state_dict()), math.inf, []
    with tqdm(total=steps, desc="fit learned_cnn", unit="step", disable=not progress) as bar:
        for step in range(1, steps + 1):
            loss = _cnn_loss(torch, net, chunks.draw(rng), pos_weight)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            bar.update(1)
            if step % eval_every == 0 or step == steps:
                with torch.no_grad():
                    value = float(np.mean([float(_cnn_loss(torch, net, b, pos_weight)) for b in val_batches]))
                history.append({"step": step, "val_loss": value})
                bar.set_postfix(loss=f"{loss.item():.3f}", val=f"{value:.3f}")
                if value < best_loss:
                    best, best_loss = copy.deepcopy(net.state_dict()), value
    net.load_state_dict(best)
    meta = {
        "trained_on": _cards(data),
        "validated_on": _cards(val),
        "steps": steps,
        "batch": batch,
        "chunk": chunk,
        "lr": lr,
        "seed": seed,
        "pos_weight": pos_weight,
        "val_loss": best_loss,
        "history": history,
        "torch": torch.__version__,
    }
    model = _cnn_export(net, config, mean, std, meta)
    models.save(model, out)
    return model


# -- learned_ae --------------------------------------------------------------------------------------------
class _Windows:
    """Per-joint windows of collision-free stretches, drawn by a seeded generator."""

    def __init__(self, series: list[Series], mean, std, config: AeConfig) -> None:
        self.config = config
        inv = 1.0 / std
        self.x = [
            models.pad_history(features.standardise(s.x, mean, inv), config.history).astype(np.float32)
            for s in series
        ]
        self.length = np.array([len(s.x) for s in series])
        self.dof = np.array([s.x.shape[1] for s in series])
        weight = (self.length * self.dof).astype(float)
        self.p = weight / weight.sum()

    def draw(self, rng: np.random.Generator, batch: int) -> np.ndarray:
        which = rng.choice(len(self.x), size=batch, p=self.p)
        rows = (rng.random(batch) * self.length[which]).astype(int)
        joints = (rng.random(batch) * self.dof[which]).astype(int)
        span = np.arange(0, self.config.history, self.config.stride)
        inputs = list(self.config.inputs)
        out = np.empty((batch, self.config.dim), dtype=np.float32)
        for b, (i, r, j) in enumerate(zip(which.tolist(), rows.tolist(), joints.tolist(), strict=True)):
            out[b] = self.x[i][r + span, j][:, inputs].reshape(-1)
        return out


def _ae_module(torch, config: AeConfig):
    nn = torch.nn
    return nn.Sequential(
        nn.Linear(config.dim, config.hidden),
        nn.ReLU(),
        nn.Linear(config.hidden, config.code),
        nn.Linear(config.code, config.hidden),
        nn.ReLU(),
        nn.Linear(config.hidden, config.dim),
    )


def fit_ae(
    data: Sequence[Path | str],
    out: Path | str,
    *,
    val: Sequence[Path | str] = (),
    config: AeConfig | None = None,
    steps: int = 4000,
    batch: int = 256,
    lr: float = 2e-3,
    eval_every: int = 250,
    seed: int = 0,
    progress: bool = True,
) -> Model:
    """Train learned_ae on the collision-free episodes of ``data`` (validated on those of ``val``) and
    write it to ``out`` (``config``: the architecture, default `AeConfig`)."""
    config = AeConfig() if config is None else config
    check_run(steps, batch, lr, eval_every)
    check_datasets(data, val)
    torch = _setup_torch(seed)
    from tqdm import tqdm

    train_series = load_series(data, labelled=False, collision_free_only=True, split="train")
    val_series = load_series(val, labelled=False, collision_free_only=True, split="val") if val else None
    mean, std = standardisation(train_series)
    windows = _Windows(train_series, mean, std, config)
    source = _Windows(val_series, mean, std, config) if val else windows
    val_rng = np.random.default_rng(seed + 1)
    val_batches = [torch.from_numpy(source.draw(val_rng, 1024)) for _ in range(4)]
    rng = np.random.default_rng(seed)
    net = _ae_module(torch, config)
    optimiser = torch.optim.Adam(net.parameters(), lr=lr)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=steps)
    best, best_loss, history = copy.deepcopy(net.state_dict()), math.inf, []
    with tqdm(total=steps, desc="fit learned_ae", unit="step", disable=not progress) as bar:
        for step in range(1, steps + 1):
            v = torch.from_numpy(windows.draw(rng, batch))
            loss = torch.mean((net(v) - v) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            schedule.step()
            bar.update(1)
            if step % eval_every == 0 or step == steps:
                with torch.no_grad():
                    value = float(np.mean([float(torch.mean((net(b) - b) ** 2)) for b in val_batches]))
                history.append({"step": step, "val_loss": value})
                bar.set_postfix(loss=f"{loss.item():.4f}", val=f"{value:.4f}")
                if value < best_loss:
                    best, best_loss = copy.deepcopy(net.state_dict()), value
    net.load_state_dict(best)
    layers = [m for m in net if hasattr(m, "weight")]
    names = ("enc1", "enc2", "dec1", "dec2")
    arrays = {}
    for name, layer in zip(names, layers, strict=True):
        arrays[f"{name}_w"] = layer.weight.detach().numpy().astype(np.float64)
        arrays[f"{name}_b"] = layer.bias.detach().numpy().astype(np.float64)
    meta = {
        "trained_on": _cards(data),
        "validated_on": _cards(val),
        "collision_free_only": True,
        "steps": steps,
        "batch": batch,
        "lr": lr,
        "seed": seed,
        "val_loss": best_loss,
        "history": history,
        "torch": torch.__version__,
        "config": asdict(config),
    }
    model = Model("learned_ae", config, mean, std, arrays, meta=meta)
    models.save(model, out)
    return model


def fit(kind: str, data: Sequence[Path | str], out: Path | str, **kwargs) -> Model:
    """`fit_cnn` or `fit_ae` by detector name."""
    if kind == "learned_cnn":
        return fit_cnn(data, out, **kwargs)
    if kind == "learned_ae":
        return fit_ae(data, out, **kwargs)
    raise ValueError(f"unknown learned detector {kind!r}; known: {', '.join(models.KINDS)}")
