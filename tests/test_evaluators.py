"""Evaluators: shapes, batch order, a real (small) learning test, the rotation symmetry after
training, the weights' round trip and refusal of corrupt files."""

import math
from dataclasses import asdict

import numpy as np
import pytest
import torch

from ge_drake.learning.training import TrainOptions, balanced_sampler, dihedral, metrics, same_run, train
from ge_drake.planning.evaluators import load_evaluator
from ge_drake.planning.evaluators.calibration import apply_calibration, fit_calibration
from ge_drake.planning.evaluators.nets import DenseNetEvaluator
from ge_drake.planning.evaluators.weights import EvaluatorError
from ge_drake.planning.generators import Candidates, grasp_mask
from ge_drake.study.stats import auc

CELLS = 224


def synthetic_samples(n: int, seed: int) -> list[dict]:
    """A 5 cm cube (the target) somewhere; a grasp at a random pixel and angle near it; the
    simple rule to learn: 2 when the grasp's center lies on the cube, else 0."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        hm = np.zeros((CELLS, CELLS), np.float32)
        r, c = rng.integers(40, 184, size=2)
        hm[r - 12 : r + 13, c - 12 : c + 13] = 0.05
        pixel = (int(r + rng.integers(-24, 25)), int(c + rng.integers(-24, 25)))
        angle = float(rng.uniform(0, np.pi))
        on = abs(pixel[0] - r) <= 12 and abs(pixel[1] - c) <= 12
        out.append(
            {
                "heightmap": torch.from_numpy(hm)[None],
                "target_mask": torch.from_numpy((hm > 0).astype(np.float32))[None],
                "action_mask": torch.from_numpy(grasp_mask(pixel, angle, CELLS))[None],
                "label": torch.tensor(2.0 if on else 0.0),
                "pixel": torch.tensor(pixel),
                "angle_rad": torch.tensor(angle),
            }
        )
    return out


class Obs:
    def __init__(self, sample):
        self.depth_heightmap_m = sample["heightmap"][0].numpy()
        self.target_mask = sample["target_mask"][0].numpy() > 0.5


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """The fast grasp evaluator trained for seconds on 256 samples of the simple rule (Adam at
    3e-3: the paper's SGD at 1e-4 takes hours, not seconds). Seven epochs: validation AUC 0.993
    and the quarter-turn test's worst mean change 0.11 in 22 s here (eight epochs of 320 took
    up to 59 s of the suite; five of 200 failed that test: median change 0.07 on a mirrored turn)."""
    out = tmp_path_factory.mktemp("fast")
    # Two threads, whatever the worker's own count: the short run's numerics depend on it, and at
    # one thread (an xdist worker's) this machine's run landed on a net that flips 11 of the
    # quarter-turn test's 64 edge grasps on the half turn (mean change 0.18; none at two threads).
    threads = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        card = train(
            None,
            out,
            TrainOptions("grasp", "fast", epochs=7, batch=16, lr=3e-3, optimizer="adam"),
            progress=False,
            train_data=synthetic_samples(256, 0),
            val_data=synthetic_samples(120, 1),
        )
    finally:
        torch.set_num_threads(threads)
    return out, card


@pytest.mark.slow
def test_a_small_rule_is_learned_in_seconds(trained):
    out, card = trained
    assert card["validation"]["auc"] > 0.9, card["validation"]  # the rule: on the cube or not
    assert (out / "learning_curves.png").stat().st_size > 1000


def test_output_shape_and_batch_order_invariance(trained):
    evaluator = load_evaluator(trained[0])
    sample = synthetic_samples(1, 5)[0]
    rng = np.random.default_rng(2)
    pixels = rng.integers(60, 160, size=(40, 2))
    angles = rng.uniform(0, np.pi, 40)
    values = evaluator(Obs(sample), Candidates("grasp", pixels, angles, np.ones(40, bool)))
    order = rng.permutation(40)
    shuffled = evaluator(Obs(sample), Candidates("grasp", pixels[order], angles[order], np.ones(40, bool)))
    assert values.shape == (40,) and np.allclose(values[order], shuffled, atol=1e-5)
    dense = DenseNetEvaluator().eval()
    with torch.inference_mode():
        two = dense(
            sample["heightmap"].expand(2, -1, -1, -1),
            sample["target_mask"].expand(2, -1, -1, -1),
            torch.stack([sample["action_mask"], torch.flip(sample["action_mask"], [-1])]),
        )
        one = dense(
            sample["heightmap"][None], sample["target_mask"][None], torch.flip(sample["action_mask"], [-1])[None]
        )
    assert two.shape == (2,) and torch.allclose(two[1:], one, atol=1e-4)


def test_a_quarter_turn_of_scene_and_action_keeps_the_value_after_training(trained):
    """Tolerance (values on a 0-2 scale): median change under 0.05 and mean under 0.15 over 64
    grasps, for each turn and mirror. The window turns with the action, but the trunk's stride-4
    grid does not, so a grasp whose center sits on the cube's edge can change its verdict with a
    pixel's shift (measured: median 0.003-0.007, mean 0.04-0.08, max up to 0.75 there)."""
    net = load_evaluator(trained[0]).net
    batch = {
        k: torch.stack([s[k] for s in synthetic_samples(64, 3)])
        for k in ("heightmap", "target_mask", "action_mask", "label", "pixel", "angle_rad")
    }
    with torch.inference_mode():
        plain = net(batch["heightmap"], batch["target_mask"], batch["pixel"], batch["angle_rad"], torch.arange(64))
        for k, mirror in ((1, False), (2, False), (3, True), (0, True)):
            turned = dihedral(batch, k, mirror)
            moved = net(
                turned["heightmap"], turned["target_mask"], turned["pixel"], turned["angle_rad"], torch.arange(64)
            )
            change = (moved - plain).abs()
            assert change.median() < 0.05 and change.mean() < 0.15, (k, mirror, change.median(), change.mean())


def test_the_dihedral_transform_moves_maps_and_actions_together():
    sample = synthetic_samples(1, 7)[0]
    batch = {k: v[None] for k, v in sample.items()}
    for k, mirror in ((1, False), (2, True), (3, False)):
        turned = dihedral(batch, k, mirror)
        pixel = tuple(int(v) for v in turned["pixel"][0])
        redrawn = grasp_mask(pixel, float(turned["angle_rad"][0]), CELLS)
        assert np.mean(redrawn != turned["action_mask"][0, 0].numpy()) < 0.002
        assert float(turned["heightmap"][0, 0][pixel]) == float(
            batch["heightmap"][0, 0][tuple(sample["pixel"].tolist())]
        )


def test_weights_round_trip_and_corrupt_files_are_refused_with_one_line(trained, tmp_path):
    out = trained[0]
    evaluator = load_evaluator(out)
    sample = synthetic_samples(1, 9)[0]
    candidates = Candidates("grasp", np.array([[100, 100], [120, 90]]), np.array([0.3, 1.2]), np.ones(2, bool))
    first = evaluator(Obs(sample), candidates)
    assert np.array_equal(first, load_evaluator(out)(Obs(sample), candidates))
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "card.json").write_text((out / "card.json").read_text())
    (broken / "model.safetensors").write_bytes((out / "model.safetensors").read_bytes()[:5000])
    with pytest.raises(EvaluatorError) as error:
        load_evaluator(broken)
    assert "model.safetensors" in str(error.value) and "\n" not in str(error.value)
    with pytest.raises(EvaluatorError, match="not found"):
        load_evaluator(tmp_path / "nowhere")
    (broken / "card.json").write_text((out / "card.json").read_text().replace('"fast"', '"densenet"', 1))
    (broken / "model.safetensors").write_bytes((out / "model.safetensors").read_bytes())
    with pytest.raises(EvaluatorError, match="does not fit the densenet architecture"):
        load_evaluator(broken)


def test_metrics_per_label_and_auc():
    values = np.array([0.1, 1.9, 1.0, 0.2])
    labels = np.array([0, 2, 1, 0])
    m = metrics("grasp", values, labels)
    assert m["auc"] == 1.0 and m["mae_label2"] == pytest.approx(0.1) and m["mae_label0"] == pytest.approx(0.15)
    assert metrics("push", values, labels)["auc"] == 1.0
    assert math.isnan(auc([0.1, 0.2], [1, 1]))


def test_the_balanced_sampler_draws_each_label_about_equally_often():
    """Pushes are 76% label 0: under L1 a net learns the median, 0, unless the draws are balanced."""
    labels = [{"label": torch.tensor(float(k))} for k in [0] * 80 + [1] * 15 + [2] * 5]
    drawn = np.array([int(labels[i]["label"]) for i in balanced_sampler(labels, torch.Generator().manual_seed(0))])
    drawn = np.concatenate(
        [drawn]
        + [
            np.array([int(labels[i]["label"]) for i in balanced_sampler(labels, torch.Generator().manual_seed(s))])
            for s in range(1, 30)
        ]
    )
    share = np.bincount(drawn, minlength=3) / len(drawn)
    assert np.all(np.abs(share - 1 / 3) < 0.04), share


def test_a_run_may_be_extended_by_more_epochs_but_not_changed():
    saved = asdict(TrainOptions("push", epochs=8))
    assert same_run(saved, asdict(TrainOptions("push", epochs=12)))
    assert not same_run(saved, asdict(TrainOptions("push", epochs=6)))
    assert not same_run(saved, asdict(TrainOptions("push", epochs=12, balance=True)))
    old = {k: v for k, v in saved.items() if k not in ("balance", "input_px")}  # a checkpoint from before them
    assert same_run(old, asdict(TrainOptions("push", epochs=8)))


def test_the_densenet_resizes_its_input_to_its_input_size():
    net = DenseNetEvaluator(input_px=64).eval()
    maps = torch.rand(2, 1, CELLS, CELLS)
    with torch.inference_mode():
        assert net(maps, maps, maps).shape == (2,)


def test_calibration_is_monotone_and_gives_the_expected_label():
    """A raw score whose label-1 frequency rises with it: the map keeps the order and returns the
    frequency (within sampling error), so that push and grasp values share one scale."""
    rng = np.random.default_rng(0)
    raw = rng.uniform(-1, 2, 4000)
    chance = np.clip(raw / 2 + 0.25, 0, 1)
    labels = (rng.random(4000) < chance).astype(float)
    calibration = fit_calibration(raw, labels)
    assert np.all(np.diff(calibration["value"]) >= 0) and np.all(np.diff(calibration["raw"]) > 0)
    probe = np.array([-0.5, 0.25, 0.75, 1.25])
    assert np.allclose(apply_calibration(probe, calibration), np.clip(probe / 2 + 0.25, 0, 1), atol=0.08)
    assert np.array_equal(apply_calibration(probe, None), probe.astype(np.float32))


def test_the_evaluator_returns_calibrated_values(trained):
    out, card = trained
    evaluator = load_evaluator(out)
    sample = synthetic_samples(1, 11)[0]
    candidates = Candidates(
        "grasp", np.array([[100, 100], [120, 90], [60, 60]]), np.array([0.3, 1.2, 2.0]), np.ones(3, bool)
    )
    with torch.inference_mode():
        raw = evaluator.net(
            sample["heightmap"][None],
            sample["target_mask"][None],
            torch.from_numpy(candidates.pixels),
            torch.from_numpy(candidates.angles_rad).float(),
        )
    assert card["calibration"]["raw"] and "validation_calibrated" in card
    assert np.allclose(
        evaluator(Obs(sample), candidates), apply_calibration(raw.numpy(), card["calibration"]), atol=1e-5
    )


@pytest.mark.parametrize("weights", ["fast", "fast-d415"])
@pytest.mark.parametrize("primitive", ["grasp", "push"])
def test_the_shipped_evaluators_card_matches_its_files_and_the_dataset(weights, primitive):
    """models/evaluators/{fast,fast-d415}/PRIMITIVE/card.json against what it describes: the weights file's
    SHA-256 and parameter count (README: 92k parameters, 188 kB of fp16 weights, 373 kB in fp32),
    the tensors' dtype, the dataset manifest's digest and the training and validation sample
    counts of data/train."""
    import hashlib
    import json
    from pathlib import Path

    from safetensors.torch import load_file

    from ge_drake.learning.dataset import is_validation_episode, read_dataset
    from ge_drake.planning.evaluators.weights import load_weights, manifest_hash
    from ge_drake.planning.policy import DEFAULT_WEIGHTS

    folder = DEFAULT_WEIGHTS.parent / weights / primitive
    card = json.loads((folder / "card.json").read_text())
    weights = (folder / "model.safetensors").read_bytes()
    assert card["weights_sha256"] == hashlib.sha256(weights).hexdigest()
    net, _ = load_weights(folder)
    assert card["parameters"] == sum(p.numel() for p in net.parameters())
    assert 91_500 <= card["parameters"] <= 92_499  # "92k"
    assert 185e3 <= len(weights) <= 191e3  # "188 kB"
    assert {str(t.dtype) for t in load_file(str(folder / "model.safetensors")).values() if t.is_floating_point()} == {
        f"torch.{card['dtype']}"
    }
    data = Path(__file__).resolve().parents[1] / card["dataset"]
    assert card["dataset_manifest_sha256"] == manifest_hash(data)
    _, episodes = read_dataset(data)
    counts = {"train": 0, "val": 0}
    for episode in episodes:
        split = "val" if is_validation_episode(episode["episode"]) else "train"
        counts[split] += sum(s["action"]["primitive"] == primitive for s in episode["samples"])
    assert (card["train_samples"], card["val_samples"]) == (counts["train"], counts["val"])
