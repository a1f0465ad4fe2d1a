"""Self-supervised finetuning (rope_learning.finetuning, Algorithm 1): the per-image loss and its
normalisation, the curriculum's and the temporal term's bookkeeping, the threshold's relaxation,
the data loaders, and finetune_perception / eval_finetune / eval_photo_perception end to end on
tiny data from the real simulator."""

import json
import math
import pathlib

import cv2
import h5py
import numpy as np
import pytest
import torch

from rope_common.node_params import shipped_model
from rope_common.testing import rosrun
from rope_learning.finetuning.data import (
    load_sequences,
    photo_paths,
    split_photos,
    to_normalized,
    to_pixels,
)
from rope_learning.finetuning.objective import batch_objective, per_image_loss, relaxed
from rope_learning.finetuning.options import FinetuneOptions
from rope_learning.perception.dense import DenseNet
from rope_learning.perception.inference import CHECKPOINT_KIND
from rope_learning.perception.model import perception_config
from rope_learning.training.checkpoints import save_checkpoint

MODEL = shipped_model("perception_c2f_cpu.pt")  # finetuning needs a coarse_to_fine model


def wavy(length_px: float, offset=(0.0, 0.0)) -> np.ndarray:
    """65 points along a gentle wave of about ``length_px`` pixels in a 224 image."""
    s = np.linspace(0.0, 1.0, 65)
    x = 112 - length_px / 2 + length_px * s + offset[0]
    y = 112 + 12 * np.sin(2 * np.pi * s) + offset[1]
    return np.stack([x, y], 1)


def draw(points: np.ndarray) -> np.ndarray:
    image = np.full((224, 224, 3), 245, np.uint8)
    cv2.polylines(
        image, [np.round(points).astype(np.int32).reshape(-1, 1, 2)], False, (200, 30, 30), 4
    )
    return image


def to_normalised(points_px: np.ndarray) -> torch.Tensor:
    return to_normalized(torch.from_numpy(points_px)).float()[None]


def test_pixels_and_normalised_coordinates_invert():
    corners = torch.tensor([[-1.0, -1.0], [1.0, 1.0], [0.0, 0.5]], dtype=torch.float64)
    expected = torch.tensor([[-0.5, -0.5], [223.5, 223.5]], dtype=torch.float64)
    torch.testing.assert_close(to_pixels(corners)[:2], expected)
    torch.testing.assert_close(to_normalized(to_pixels(corners)), corners)


def test_the_per_image_loss_is_per_rendered_pixel_and_prefers_the_rope():
    options = FinetuneOptions()
    losses = {}
    for length in (80.0, 160.0):
        truth = wavy(length)
        image = torch.from_numpy(draw(truth))[None]
        on = float(per_image_loss(image, to_normalised(truth), options))
        off = float(per_image_loss(image, to_normalised(wavy(length, (0, 14))), options))
        losses[length] = on
        assert on < -3.0, f"a chain on a {length} px rope scores {on}"
        assert off > on + 3.0, f"14 px beside the rope {off}, on it {on}"
    # Per rendered rope pixel: a rope twice as long scores about the same.
    assert abs(losses[80.0] - losses[160.0]) < 0.25 * abs(losses[160.0]), losses
    # Differentiable with respect to the points.
    points = to_normalised(wavy(120.0, (0, 3))).requires_grad_(True)
    per_image_loss(torch.from_numpy(draw(wavy(120.0)))[None], points, options).sum().backward()
    assert points.grad is not None and float(points.grad.abs().sum()) > 0


def objective(mode, values, units, threshold=-1.0):
    losses = torch.tensor(values, dtype=torch.float64, requires_grad=True)
    points = torch.zeros(len(values), 65, 2, dtype=torch.float64)
    points[:, :, 0] = torch.arange(len(values), dtype=torch.float64)[:, None] * 2.0  # 2 px apart
    points.requires_grad_(True)
    options = FinetuneOptions(mode=mode, temporal_weight=0.5)
    loss, counts = batch_objective(losses, points, units, threshold, options)
    return losses, points, loss, counts


UNITS = [(0, 1), (2, 3), (4, 5), (6,), (7,)]
#           both below, mixed (3 worse), both above, single below, single above
VALUES = [-2.0, -3.0, -5.0, 0.5, 1.0, 2.0, -1.5, 0.0]


def test_image_loss_mode_uses_every_sample():
    losses, _, loss, counts = objective("image_loss", VALUES, UNITS)
    assert counts["effective"] == counts["below"] == 8 and counts["temporal"] == 0
    assert loss.item() == pytest.approx(np.mean(VALUES))


def test_the_curriculum_keeps_only_samples_below_the_threshold():
    losses, _, loss, counts = objective("curriculum", VALUES, UNITS)
    below = [-2.0, -3.0, -5.0, -1.5]
    assert (counts["below"], counts["temporal"], counts["effective"]) == (4, 0, 4)
    assert counts["loss_sum"] == pytest.approx(sum(below))
    assert loss.item() == pytest.approx(np.mean(below))
    loss.backward()
    assert losses.grad.tolist() == pytest.approx([0.25, 0.25, 0.25, 0, 0, 0, 0.25, 0])


def test_the_temporal_term_pulls_the_worse_frame_of_a_mixed_pair_only():
    losses, points, loss, counts = objective("curriculum_temporal", VALUES, UNITS)
    assert (counts["below"], counts["temporal"], counts["effective"]) == (4, 1, 5)
    # Four image losses and 0.5 * mean |S_2 - S_3|^2 = 0.5 * 4 px^2, over five terms.
    assert loss.item() == pytest.approx((sum([-2.0, -3.0, -5.0, -1.5]) + 2.0) / 5)
    loss.backward()
    grad = points.grad
    assert float(grad[3].abs().sum()) > 0  # the worse frame moves
    assert float(grad[2].abs().sum()) == 0  # the better one is a fixed target
    assert float(grad[[0, 1, 4, 5, 6, 7]].abs().sum()) == 0


def test_nothing_below_the_threshold_gives_no_loss():
    _, _, loss, counts = objective("curriculum_temporal", [1.0, 2.0], [(0, 1)])
    assert loss is None and counts["effective"] == 0


def test_relaxing_admits_more():
    assert relaxed(-10.0, 0.98) == pytest.approx(-9.8)
    assert relaxed(2.0, 0.98) > 2.0
    with pytest.raises(ValueError, match="mode"):
        FinetuneOptions(mode="temporal")
    with pytest.raises(ValueError, match="quantile"):
        FinetuneOptions(quantile=0.0)
    with pytest.raises(ValueError, match="sigma_px is -1"):
        FinetuneOptions(sigma_px=-1.0)


def test_photo_split_holds_back_every_fifth(tmp_path):
    (tmp_path / "images").mkdir()
    for n in range(12):
        cv2.imwrite(str(tmp_path / "images" / f"img{n}.jpg"), np.zeros((8, 8, 3), np.uint8))
    paths = photo_paths(tmp_path)
    assert [p.stem for p in paths[:3]] == ["img0", "img1", "img2"]  # numeric order
    held, train = split_photos(paths, "heldout"), split_photos(paths, "train")
    assert [p.stem for p in held] == ["img4", "img9"]
    assert len(train) == 10 and not set(train) & set(held)
    assert split_photos(paths, "all") == paths
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="no .jpg"):
        photo_paths(tmp_path / "empty")
    with pytest.raises(ValueError, match="not a folder"):
        photo_paths(tmp_path / "nowhere")


def real_sequences(make_dataset, out: pathlib.Path, seed: int, *extra) -> pathlib.Path:
    """Three real-domain sequences of three actions (conftest's generate_dataset, more arguments
    ``extra``)."""
    return make_dataset(out, "dynamics", 3, seed, "--domain", "real", *extra, steps=3)


@pytest.fixture(scope="module")
def sequences(tmp_path_factory, make_dataset):
    return real_sequences(make_dataset, tmp_path_factory.mktemp("seq") / "real.h5", 11)


def test_sequences_load_as_frames_and_neighbouring_pairs(sequences, tmp_path):
    data = load_sequences(sequences)
    assert data.images.shape == (12, 224, 224, 3) and data.truth.shape == (12, 65, 2)
    assert data.units[:3] == [(0, 1), (1, 2), (2, 3)] and (3, 4) not in data.units
    assert len(data.units) == 9
    flat = tmp_path / "flat.h5"
    with h5py.File(flat, "w") as f:
        f["images"] = np.zeros((2, 224, 224, 3), np.uint8)
        f["states"] = np.zeros((2, 65, 2), np.float32)
    with pytest.raises(ValueError, match="expected sequences"):
        load_sequences(flat)


def test_finetune_and_evaluation_tools_end_to_end(sequences, tmp_path):
    out = tmp_path / "ft" / "checkpoint.pt"  # in the run folder, with checkpoint.png, card.json
    common = [
        "--model",
        MODEL,
        "--sequences",
        sequences,
        "--validation",
        sequences,
        "--out",
        out.parent,
        "--pairs-per-batch",
        3,
        "--quantile",
        0.5,
        "--threads",
        1,
        "--quiet",
    ]
    first = rosrun("rope_learning_py", "finetune_perception", *common, "--epochs", 1)
    assert first.returncode == 0, first.stderr
    card = json.loads((out.parent / "card.json").read_text())
    entry = card["final"]
    assert entry["epoch"] == 1 and entry["effective"] >= entry["below"] > 0
    assert math.isfinite(entry["val_rms_m"]) and out.with_suffix(".png").stat().st_size > 1000
    # The same command with more epochs resumes after the first.
    again = rosrun("rope_learning_py", "finetune_perception", *common, "--epochs", 2)
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stdout + again.stderr
    history = json.loads((out.parent / "card.json").read_text())["history"]
    assert [h["epoch"] for h in history] == [1, 2]
    assert history[0]["initial_threshold"] == history[1]["initial_threshold"]
    # Refused: a resume with other options, no data at all.
    other = rosrun(
        "rope_learning_py", "finetune_perception", *common, "--epochs", 2, "--mode", "curriculum"
    )
    assert other.returncode == 1 and "remove the file" in other.stderr
    nothing = rosrun(
        "rope_learning_py", "finetune_perception", "--model", MODEL, "--out", out.parent
    )
    assert nothing.returncode == 2 and "give --sequences and/or --photos" in nothing.stderr
    # A dense model's chain is decoded without a gradient: refused by name.
    dense = tmp_path / "dense.pt"
    config = perception_config("dense", "cpu", widths=[4, 4, 8, 8, 8])
    save_checkpoint(dense, CHECKPOINT_KIND, config, DenseNet(config))
    refused = rosrun(
        "rope_learning_py",
        "finetune_perception",
        "--model",
        dense,
        "--sequences",
        sequences,
        "--out",
        tmp_path / "dense_ft",
        "--quiet",
    )
    assert refused.returncode == 1 and "is a dense model" in refused.stderr
    # batch_norm mode: the weights stay, the batch norms' statistics are the new frames'.
    bn_out = tmp_path / "bn" / "checkpoint.pt"
    bn = rosrun(
        "rope_learning_py",
        "finetune_perception",
        "--model",
        MODEL,
        "--sequences",
        sequences,
        "--out",
        bn_out.parent,
        "--mode",
        "batch_norm",
        "--epochs",
        1,
        "--threads",
        1,
        "--quiet",
    )
    assert bn.returncode == 0, bn.stderr
    before = torch.load(MODEL, weights_only=True)["state_dict"]
    after = torch.load(bn_out, weights_only=True)["state_dict"]
    weights = [k for k in before if k.endswith("weight")]
    stats = [k for k in before if k.endswith("running_mean")]
    assert weights and stats
    assert all(torch.equal(before[k], after[k]) for k in weights)
    assert any(not torch.allclose(before[k], after[k]) for k in stats)
    # --freeze-batch-norm: the other way round, the statistics stay and the weights move.
    frozen_out = tmp_path / "frozen" / "checkpoint.pt"
    frozen = rosrun(
        "rope_learning_py",
        "finetune_perception",
        *common,
        "--out",  # the last --out is the one taken
        frozen_out.parent,
        "--freeze-batch-norm",
        "--epochs",
        1,
    )
    assert frozen.returncode == 0, frozen.stderr
    after = torch.load(frozen_out, weights_only=True)["state_dict"]
    assert all(torch.equal(before[k], after[k]) for k in stats)
    assert any(not torch.equal(before[k], after[k]) for k in weights)
    # eval_finetune: one JSON line with both models, the table and plots.
    evaluated = rosrun(
        "rope_learning_py",
        "eval_finetune",
        "--data",
        sequences,
        "--model",
        f"pretrained={MODEL}",
        "--model",
        f"finetuned={out}",
        "--out",
        tmp_path / "eval",
        "--overlays",
        2,
        "--refine",
        "--json",
    )
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout.strip().splitlines()[-1])
    rows = result["models"]
    assert [m["model"] for m in rows] == [
        "pretrained",
        "pretrained+refine",
        "finetuned",
        "finetuned+refine",
    ]
    assert [m["refined"] for m in rows] == [False, True, False, True]
    assert rows[0]["rms_vs_first"] == 1.0
    assert rows[1]["rms_m"] != rows[0]["rms_m"]  # refine_image moved the chains
    assert math.isfinite(result["truth_mean_image_loss"])
    for row in result["models"]:
        assert -1.0 <= row["loss_rms_spearman"] <= 1.0
        assert 0.0 <= row["scores_below_truth"] <= 1.0
        # A curve's distance to the other is at most its points' distances to their partners.
        assert 0.0 <= row["off_rope_m"] <= row["max_dev_m"]
        assert 0.0 <= row["missed_m"] <= row["max_dev_m"]
        assert row["length_ratio_median"] > 0.0
    for name in ("results.json", "table.md", "rms.png", "overlays.png"):
        assert (tmp_path / "eval" / name).stat().st_size > 100
    # eval_photo_perception on two drawn "photos" with masks, refined too.
    photos = tmp_path / "photos"
    (photos / "images").mkdir(parents=True)
    (photos / "masks").mkdir()
    for n in range(5):
        rope = wavy(300.0, (60, 40 + 10 * n)) * np.array([1.6, 1.0])
        image = np.zeros((300, 400, 3), np.uint8)
        mask = np.zeros((300, 400), np.uint8)
        poly = np.round(rope).astype(np.int32).reshape(-1, 1, 2)
        cv2.polylines(image, [poly], False, (40, 200, 230), 9)
        cv2.polylines(mask, [poly], False, 255, 9)
        cv2.imwrite(str(photos / "images" / f"img{n}.jpg"), image)
        cv2.imwrite(str(photos / "masks" / f"img{n}.png"), mask)
    photo_eval = rosrun(
        "rope_learning_py",
        "eval_photo_perception",
        "--model",
        f"pretrained={MODEL}",
        "--photos",
        photos,
        "--split",
        "all",
        "--refine",
        "--out",
        tmp_path / "photo_eval",
        "--overlays",
        1,
        "--json",
    )
    assert photo_eval.returncode == 0, photo_eval.stderr
    summary = json.loads(photo_eval.stdout.strip().splitlines()[-1])
    entry = summary["models"][0]
    assert summary["count"] == 5
    for key in ("network_coverage", "network_precision", "refined_coverage", "refined_precision"):
        assert 0.0 <= entry[key] <= 1.0
    assert (tmp_path / "photo_eval" / "per_photo.csv").read_text().count("\n") == 6
    missing = rosrun(
        "rope_learning_py",
        "eval_photo_perception",
        "--model",
        f"x={MODEL}",
        "--photos",
        tmp_path / "nowhere",
    )
    assert missing.returncode == 1 and "eval_photo_perception:" in missing.stderr


def test_eval_factors_compares_the_same_states_with_a_factor_hidden(
    sequences, tmp_path, make_dataset
):
    hidden = real_sequences(
        make_dataset, tmp_path / "no_arm.h5", 11, "--real-without", "arm,colours"
    )
    other = real_sequences(make_dataset, tmp_path / "other.h5", 12)
    result = rosrun(
        "rope_learning_py",
        "eval_factors",
        "--data",
        f"real={sequences}",
        "--data",
        f"without_arm_colours={hidden}",
        "--data",
        f"other_seed={other}",
        "--model",
        f"plain={MODEL}",
        "--out",
        tmp_path / "factors",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    rows = json.loads(result.stdout.strip().splitlines()[-1])["rows"]
    assert [r["same_states"] for r in rows] == [True, True, False]
    assert rows[0]["rms_vs_first"]["plain"] == 1.0
    assert rows[1]["rms_m"]["plain"] != rows[0]["rms_m"]["plain"]  # other images, other answers
    for name in ("results.json", "table.md", "factors.png"):
        assert (tmp_path / "factors" / name).stat().st_size > 100
    bad = rosrun("rope_learning_py", "eval_factors", "--data", sequences, "--model", f"p={MODEL}")
    assert bad.returncode == 2 and "expected LABEL=TEST.h5" in bad.stderr
    missing = rosrun(
        "rope_learning_py",
        "eval_factors",
        "--data",
        f"x={tmp_path / 'none.h5'}",
        "--model",
        f"p={MODEL}",
    )
    assert missing.returncode == 1 and "does not exist" in missing.stderr
