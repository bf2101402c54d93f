"""Training an evaluator on a collected dataset, on the CPU: the dihedral augmentation, the
loop with its checkpoints and resume, validation and the card. The loss, the optimiser and the
files written are described where the command is: `ge_drake/train.py`
(`python -m ge_drake.train --help`).
"""

from __future__ import annotations

import io
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import torch
from torch.utils.data import DataLoader, Subset, WeightedRandomSampler
from tqdm import tqdm

from ge_drake.core.files import atomic_save_figure, atomic_write_bytes
from ge_drake.core.signals import signals_deferred
from ge_drake.core.timing import Stopwatch
from ge_drake.learning.samples import EvaluatorSamples
from ge_drake.planning.evaluators.calibration import apply_calibration, fit_calibration
from ge_drake.planning.evaluators.nets import ARCHITECTURES, FastEvaluator
from ge_drake.planning.evaluators.weights import manifest_hash, save_weights
from ge_drake.study.stats import auc

matplotlib.use("Agg")
torch.set_flush_denormal(True)
from matplotlib import pyplot as plt  # noqa: E402  (after choosing the headless backend)


@dataclass(frozen=True)
class TrainOptions:
    primitive: str
    arch: str = "fast"
    epochs: int = 30
    batch: int = 16
    lr: float = 1e-4
    momentum: float = 0.9
    weight_decay: float = 2e-5
    optimizer: str = "sgd"
    seed: int = 0
    scene_fraction: float = 1.0  # of the training scenes (the learning curve's 25%, 50%, 100%)
    augment: bool = True
    balance: bool = False  # draw training samples label-balanced (each label equally often)
    input_px: int = 224  # densenet only: the maps are resized to this before the network
    camera: str = "ideal"  # the cache to train on: the collection's camera, or a re-render (dataset.cache_dir)


# ------------------------------------------------------------------ the dihedral augmentation
def dihedral(batch: dict[str, torch.Tensor], k: int, mirror: bool) -> dict[str, torch.Tensor]:
    """The batch with its world turned by k * 90 degrees about the workspace center, then mirrored
    in x (col) if `mirror`: maps, pixels and angles together. Pixel (row, col) is world (y, x):
    a quarter turn takes (row, col) to (col, W - 1 - row) and an angle a to a + pi/2; the mirror
    takes col to W - 1 - col and a to pi - a."""
    out = dict(batch)
    w = batch["heightmap"].shape[-1]
    pixel, angle = batch["pixel"].clone(), batch["angle_rad"].clone()
    maps = {key: batch[key] for key in ("heightmap", "target_mask", "action_mask")}
    for _ in range(k % 4):
        maps = {key: torch.flip(m.transpose(-1, -2), dims=[-1]) for key, m in maps.items()}
        pixel = torch.stack([pixel[:, 1], w - 1 - pixel[:, 0]], 1)
        angle = angle + math.pi / 2
    if mirror:
        maps = {key: torch.flip(m, dims=[-1]) for key, m in maps.items()}
        pixel = torch.stack([pixel[:, 0], w - 1 - pixel[:, 1]], 1)
        angle = math.pi - angle
    out.update(maps, pixel=pixel, angle_rad=torch.remainder(angle, 2 * math.pi))
    return out


def forward(net: torch.nn.Module, batch: dict[str, torch.Tensor]) -> torch.Tensor:
    if isinstance(net, FastEvaluator):
        return net(
            batch["heightmap"],
            batch["target_mask"],
            batch["pixel"],
            batch["angle_rad"],
            torch.arange(len(batch["pixel"])),
        )
    # bf16 autocast: these cores have AMX, and DenseNet-121 ran 2-3x faster than fp32 with it.
    with torch.autocast("cpu", dtype=torch.bfloat16):
        values = net(batch["heightmap"], batch["target_mask"], batch["action_mask"])
    return values.float()


def metrics(primitive: str, values: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    """MAE per label and the primitive's AUC (grasp: 2 against the rest; push: 1 against 0)."""
    out = {"mae": float(np.abs(values - labels).mean()) if len(labels) else float("nan")}
    for k in range(3):
        chosen = labels == k
        out[f"mae_label{k}"] = float(np.abs(values[chosen] - k).mean()) if chosen.any() else float("nan")
    if primitive == "grasp":
        out["auc"] = auc(values, labels == 2)
    else:
        keep = labels <= 1
        out["auc"] = auc(values[keep], labels[keep] == 1)
    return out


def predict(net: torch.nn.Module, data, batch: int = 32) -> np.ndarray:
    net.eval()
    values = []
    with torch.inference_mode():
        for b in DataLoader(data, batch_size=batch, shuffle=False, collate_fn=_collate):
            values.append(forward(net, b).float().numpy())
    return np.concatenate(values) if values else np.zeros(0)


def _collate(items: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key in items[0]:
        values = [item[key] for item in items]
        out[key] = torch.stack(values) if isinstance(values[0], torch.Tensor) else values
    return out


def labels_of(data) -> np.ndarray:
    if isinstance(data, Subset):
        return labels_of(data.dataset)[np.asarray(data.indices)]
    if hasattr(data, "labels"):
        return np.asarray(data.labels())
    return np.array([int(data[i]["label"]) for i in range(len(data))])


def balanced_sampler(data, generator: torch.Generator) -> WeightedRandomSampler:
    """One epoch of len(data) draws with replacement, each label equally likely: under L1 a
    rare label is otherwise learned as the common one (the median), as pushes were (README)."""
    labels = labels_of(data)
    frequency = np.bincount(labels, minlength=3).astype(float)
    weights = 1.0 / frequency[labels]
    return WeightedRandomSampler(torch.from_numpy(weights), len(labels), replacement=True, generator=generator)


def training_subset(train: EvaluatorSamples, fraction: float, seed: int):
    """The training samples of a seeded `fraction` of the training scenes (whole scenes)."""
    if fraction >= 1.0:
        return train
    episodes = np.unique(train.episodes())
    keep = set(np.random.default_rng(seed).permutation(episodes)[: max(1, int(round(fraction * len(episodes))))])
    return Subset(train, [i for i, e in enumerate(train.episodes()) if e in keep])


# ------------------------------------------------------------------ the loop
def train(
    data_dir: Path,
    out: Path,
    options: TrainOptions,
    *,
    command: str = "",
    progress: bool = True,
    train_data=None,
    val_data=None,
) -> dict[str, Any]:
    """Trains (or resumes) and writes OUT; returns the card. `train_data`/`val_data` replace the
    dataset's splits (tests)."""
    if options.arch not in ARCHITECTURES:
        raise ValueError(f"--arch: {options.arch!r}; expected one of {sorted(ARCHITECTURES)}")
    out = Path(out)
    train_set, val_set = train_data, val_data
    if train_set is None:
        train_set = EvaluatorSamples(data_dir, options.primitive, "train", camera=options.camera)
        train_set = training_subset(train_set, options.scene_fraction, options.seed)
    if val_set is None:
        val_set = EvaluatorSamples(data_dir, options.primitive, "val", camera=options.camera)
    val_labels = np.array([float(val_set[i]["label"]) for i in range(len(val_set))])
    torch.manual_seed(options.seed)
    net, arguments, opt = _network_and_optimizer(options)
    checkpoint = out / "checkpoint.pt"
    history, best = _resume(checkpoint, net, opt, options)
    rng = np.random.default_rng([options.seed, len(history)])
    clock = Stopwatch()
    bar = tqdm(range(len(history), options.epochs), desc=f"{options.arch} {options.primitive}", disable=not progress)
    for epoch in bar:
        losses = _train_epoch(net, opt, train_set, options, epoch, rng)
        figures = metrics(options.primitive, predict(net, val_set), val_labels)
        history.append(
            {
                "epoch": epoch + 1,
                "train_l1": float(np.mean(losses)) if losses else float("nan"),
                **{f"val_{k}": v for k, v in figures.items()},
                "wall_s": clock.elapsed_s,
            }
        )
        if best is None or _better(figures, best["metrics"]):
            best = {
                "epoch": epoch + 1,
                "metrics": figures,
                "net": {k: v.detach().clone() for k, v in net.state_dict().items()},
            }
        bar.set_postfix_str(f"loss {history[-1]['train_l1']:.3f} val mae {figures['mae']:.3f} auc {figures['auc']:.3f}")
        with signals_deferred():  # an interrupt waits for the epoch's checkpoint
            _save_checkpoint(checkpoint, net, opt, options, history, best)
    bar.close()
    net.load_state_dict(best["net"])
    card = _card(net, arguments, options, data_dir, history, best, train_set, val_set, val_labels, command)
    save_weights(out, net, card)
    plot_curves(history, out / "learning_curves.png", f"{options.arch} {options.primitive}", options.balance)
    return card


def _network_and_optimizer(options: TrainOptions):
    """The untrained network, its constructor's arguments, and the optimiser."""
    arguments = {"primitive": options.primitive}
    if options.arch == "densenet":
        arguments["input_px"] = options.input_px
    net = ARCHITECTURES[options.arch](**arguments)
    opt = (
        torch.optim.SGD(net.parameters(), lr=options.lr, momentum=options.momentum, weight_decay=options.weight_decay)
        if options.optimizer == "sgd"
        else torch.optim.Adam(net.parameters(), lr=options.lr, weight_decay=options.weight_decay)
    )
    return net, arguments, opt


def _resume(checkpoint: Path, net, opt, options: TrainOptions) -> tuple[list[dict[str, Any]], dict[str, Any] | None]:
    """The history and best epoch so far, the network, optimiser and torch RNG restored from the
    checkpoint (none: a fresh start)."""
    if not checkpoint.exists():
        return [], None
    state = torch.load(checkpoint, weights_only=False)
    if not same_run(state["options"], asdict(options)):
        raise ValueError(
            f"{checkpoint}: made with other options {state['options']}; expected the same "
            "(only --epochs may grow), or another --out"
        )
    net.load_state_dict(state["net"])
    opt.load_state_dict(state["optimizer"])
    torch.set_rng_state(state["torch_rng"])
    return state["history"], state["best"]


def _train_epoch(net, opt, train_set, options: TrainOptions, epoch: int, rng: np.random.Generator) -> list[float]:
    """One pass over the training set (balanced or shuffled, seeded by the epoch); the losses."""
    net.train()
    losses = []
    generator = torch.Generator().manual_seed(options.seed * 1000 + epoch)
    if options.balance:
        loader = DataLoader(
            train_set, batch_size=options.batch, collate_fn=_collate, sampler=balanced_sampler(train_set, generator)
        )
    else:
        loader = DataLoader(train_set, batch_size=options.batch, shuffle=True, collate_fn=_collate, generator=generator)
    for batch in loader:
        if options.augment:
            batch = dihedral(batch, int(rng.integers(4)), bool(rng.integers(2)))
        loss = torch.nn.functional.l1_loss(forward(net, batch), batch["label"].float())
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    return losses


def _card(
    net, arguments, options: TrainOptions, data_dir, history, best, train_set, val_set, val_labels, command: str
) -> dict[str, Any]:
    """card.json: how the weights were made and what they scored, with the calibration fitted on
    the training split's frequencies (calibration.py)."""
    calibration = fit_calibration(predict(net, train_set), labels_of(train_set))
    return {
        "architecture": options.arch,
        "arguments": arguments,
        "primitive": options.primitive,
        "dataset": str(data_dir),
        "dataset_manifest_sha256": manifest_hash(data_dir) if data_dir else None,
        "training": asdict(options),
        "epochs": len(history),
        "best_epoch": best["epoch"],
        "validation": best["metrics"],
        "history": history,
        "command": command,
        "calibration": calibration,
        "validation_calibrated": metrics(
            options.primitive, apply_calibration(predict(net, val_set), calibration), val_labels
        ),
        "train_samples": len(train_set),
        "val_samples": len(val_set),
    }


def same_run(saved: dict[str, Any], asked: dict[str, Any]) -> bool:
    """Whether a checkpoint's options are the asked ones, but for more epochs (a run extended)."""
    saved = {**TrainOptions(primitive=asked["primitive"]).__dict__, **saved}  # options added since
    return {k: v for k, v in saved.items() if k != "epochs"} == {
        k: v for k, v in asked.items() if k != "epochs"
    } and asked["epochs"] >= saved["epochs"]


def _better(a: dict[str, float], b: dict[str, float]) -> bool:
    """Higher AUC wins; a lower MAE breaks a tie or an undefined AUC."""
    if math.isfinite(a["auc"]) and math.isfinite(b["auc"]) and a["auc"] != b["auc"]:
        return a["auc"] > b["auc"]
    return a["mae"] < b["mae"]


def checkpoint_epochs(path: Path) -> int:
    """How many epochs a checkpoint holds (0 where there is none)."""
    if not Path(path).is_file():
        return 0
    return len(torch.load(path, map_location="cpu", weights_only=False)["history"])


def _save_checkpoint(path: Path, net, opt, options: TrainOptions, history, best) -> None:
    buffer = io.BytesIO()
    torch.save(
        {
            "net": net.state_dict(),
            "optimizer": opt.state_dict(),
            "options": asdict(options),
            "history": history,
            "best": best,
            "torch_rng": torch.get_rng_state(),
        },
        buffer,
    )
    atomic_write_bytes(path, buffer.getvalue())


def plot_curves(history: list[dict[str, Any]], path: Path, title: str, balanced: bool = False) -> None:
    epochs = [h["epoch"] for h in history]
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    left.plot(
        epochs,
        [h["train_l1"] for h in history],
        label="training L1 (label-balanced draws)" if balanced else "training L1",
    )
    left.plot(epochs, [h["val_mae"] for h in history], label="validation MAE")
    left.set_xlabel("epoch")
    left.legend()
    right.plot(epochs, [h["val_auc"] for h in history], color="C2")
    right.set_xlabel("epoch")
    right.set_ylabel("validation AUC")
    figure.suptitle(title)
    figure.tight_layout()
    atomic_save_figure(path, figure, dpi=100)
    plt.close(figure)
