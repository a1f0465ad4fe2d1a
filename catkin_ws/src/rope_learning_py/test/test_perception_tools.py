"""train_perception, eval_perception, estimate_image and bench_perception end to end on a tiny
dataset made by the real simulator (generate_dataset): files, cards, resume, JSON lines, and
errors with a non-zero exit."""

import json
import math

import cv2
import numpy as np
import pytest
import torch

from rope_common.testing import rosrun

TINY_CONFIG = """
model:
  kind: coarse_to_fine
  preset: cpu
  widths: [4, 4, 8, 8, 8]
  coarse_hidden: [32]
  refine_hidden: [16]
training:
  epochs: 2
  batch_size: 8
  learning_rate: 0.001
  validation_shards: 1
  refine_teacher_sigma_m: 0.03
"""


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("perc") / "tiny.h5"
    result = rosrun(
        "panda_bullet_sim",
        "generate_dataset",
        "--kind",
        "perception",
        "--count",
        24,
        "--shard-size",
        12,
        "--seed",
        7,
        "--out",
        out,
    )
    assert result.returncode == 0, result.stderr
    return out


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory):
    folder = tmp_path_factory.mktemp("trained")
    config = folder / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    out = folder / "tiny" / "checkpoint.pt"  # in the run folder, with checkpoint.png, card.json
    result = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        config,
        "--data",
        dataset,
        "--out",
        out.parent,
        "--quiet",
    )
    assert result.returncode == 0, result.stderr
    return out, config, result


def test_channels_last_training_gives_the_same_run(dataset, tmp_path):
    """channels_last changes the memory layout only: one epoch each way, the same losses and
    validation error (up to float rounding), and a channels-last checkpoint loads as usual."""
    from rope_learning.perception.inference import load_perception_model
    from rope_learning.perception.model import perception_config  # noqa: PLC0415
    from rope_learning.perception.training import PerceptionTrainOptions, train_perception

    config = perception_config(
        "coarse_to_fine", "cpu", widths=[4, 4, 8, 8, 8], coarse_hidden=[32], refine_hidden=[16]
    )
    metrics = {}
    for layout in (True, False):
        options = PerceptionTrainOptions(epochs=1, batch_size=8, channels_last=layout)
        out = tmp_path / f"layout_{layout}.pt"
        metrics[layout] = train_perception(config, options, dataset, out, progress=False, log=str)
        load_perception_model(out)
    for key in ("train_loss", "val_rms_m", "train_rms_m"):
        assert metrics[True][key] == pytest.approx(metrics[False][key], rel=1e-3), key


def test_distance_loss_and_aux_head_train_and_bad_values_are_refused(dataset, tmp_path):
    """A tiny run with the distance loss and the auxiliary head: finite losses, a checkpoint
    that loads; point_loss of another name and aux_weight without aux_head are refused."""
    from rope_learning.perception.inference import load_perception_model
    from rope_learning.perception.model import perception_config  # noqa: PLC0415
    from rope_learning.perception.training import PerceptionTrainOptions, train_perception

    tiny = {"widths": [4, 4, 8, 8, 8], "coarse_hidden": [32], "refine_hidden": [16]}
    config = perception_config("coarse_to_fine", "cpu", aux_head=True, **tiny)
    options = PerceptionTrainOptions(epochs=1, batch_size=8, point_loss="distance", aux_weight=1.0)
    out = tmp_path / "aux.pt"
    metrics = train_perception(config, options, dataset, out, progress=False, log=str)
    assert np.isfinite(metrics["train_loss"]) and metrics["train_loss"] > 0
    model, _ = load_perception_model(out)
    assert model.aux_head is not None
    with pytest.raises(ValueError, match="point_loss is 'cubic'"):
        train_perception(
            config,
            PerceptionTrainOptions(epochs=1, point_loss="cubic"),
            dataset,
            tmp_path / "bad.pt",
            progress=False,
            log=str,
        )
    plain = perception_config("coarse_to_fine", "cpu", **tiny)
    with pytest.raises(ValueError, match="aux_weight is 1.0, but the model has no aux_head"):
        train_perception(plain, options, dataset, tmp_path / "bad.pt", progress=False, log=str)


def test_training_writes_checkpoint_curves_and_card_and_resumes(trained, dataset):
    out, config, result = trained
    assert out.with_suffix(".png").stat().st_size > 1000
    card = json.loads((out.parent / "card.json").read_text())
    assert card["config"]["kind"] == "coarse_to_fine" and card["config"]["widths"] == [
        4,
        4,
        8,
        8,
        8,
    ]
    assert card["data"]["train_images"] == 12 and card["data"]["validation_images"] == 12
    assert card["data"]["seed"] == 7 and card["command"].startswith("train_perception")
    assert card["metrics"]["epoch"] == 2 and card["metrics"]["val_rms_m"] > 0
    assert card["checkpoint"] == "checkpoint.pt"
    payload = torch.load(out, weights_only=True)
    assert [h["epoch"] for h in payload["history"]] == [1, 2]
    again = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        config,
        "--data",
        dataset,
        "--out",
        out.parent,
        "--quiet",
    )
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stdout and "finished all 2 epochs" in again.stdout
    refused = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        config,
        "--data",
        dataset,
        "--out",
        out.parent,
        "--learning-rate",
        0.01,
        "--quiet",
    )
    assert refused.returncode == 1 and "remove the file or pass another --out" in refused.stderr
    summary = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        config,
        "--data",
        dataset,
        "--out",
        out.parent,
        "--quiet",
        "--json",
    )
    assert summary.returncode == 0, summary.stderr
    assert json.loads(summary.stdout)["epoch"] == 2  # one line: the final metrics


def test_training_errors_exit_1_with_the_reason(dataset, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("training:\n  epochs: 1\n  colour: red\n")
    result = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        bad,
        "--data",
        dataset,
        "--out",
        tmp_path / "x",
    )
    assert result.returncode == 1 and "colour" in result.stderr
    result = rosrun(
        "rope_learning_py",
        "train_perception",
        "--data",
        tmp_path / "none.h5",
        "--out",
        tmp_path / "x",
    )
    assert result.returncode == 1 and "does not exist" in result.stderr
    usage = rosrun(
        "rope_learning_py",
        "train_perception",
        "--data",
        tmp_path / "none.h5",
        "--out",
        tmp_path / "x",
        "--appearance-basic",
    )
    assert usage.returncode == 2 and "--appearance-basic needs --appearance" in usage.stderr


def test_eval_prints_one_json_line_and_writes_overlays(trained, dataset, tmp_path):
    out, _, _ = trained
    result = rosrun(
        "rope_learning_py",
        "eval_perception",
        "--model",
        out,
        "--data",
        dataset,
        "--json",
        "--out",
        tmp_path / "ov",
        "--overlay-count",
        3,
    )
    assert result.returncode == 0, result.stderr
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1
    metrics = json.loads(lines[0])
    assert metrics["images"] == 24 and metrics["kind"] == "coarse_to_fine"
    assert (
        0 < metrics["mean_dev_m"] <= metrics["rms_m"] * 1.5
        and metrics["max_dev_m"] >= metrics["mean_dev_m"]
    )
    for key in ("off_rope_m", "missed_m"):  # curves, at most the points' distances to partners
        assert 0.0 <= metrics[key] <= metrics["max_dev_m"]
    assert metrics["length_ratio_median"] > 0.0
    groups = metrics["by_crossings"]  # every image in one group, whose errors are the images'
    assert sum(g["images"] for g in groups) == 24
    assert {g["crossings"] for g in groups} <= {"0", "1", "2", "3+"}
    assert math.isclose(
        sum(g["images"] * g["rms_m"] ** 2 for g in groups) / 24, metrics["rms_m"] ** 2, rel_tol=1e-5
    )
    assert len(list((tmp_path / "ov").glob("overlay_*.png"))) == 3
    assert json.loads((tmp_path / "ov" / "results.json").read_text())["rms_m"] == metrics["rms_m"]
    text = rosrun("rope_learning_py", "eval_perception", "--model", out, "--data", dataset)
    assert text.returncode == 0 and "RMS" in text.stdout and "off the rope" in text.stdout
    assert "true rope crossing itself" in text.stdout
    bad = rosrun("rope_learning_py", "eval_perception", "--model", dataset, "--data", dataset)
    assert bad.returncode == 1 and "cannot be read" in bad.stderr


def test_eval_measures_the_tracking_mode(trained, dataset):
    out, _, _ = trained

    def tracking(error, *extra):
        args = ["--model", out, "--data", dataset, "--json", "--tracking-error-m", error]
        return rosrun("rope_learning_py", "eval_perception", *args, *extra)

    near, far = tracking(0.0), tracking(0.5)
    assert near.returncode == 0 and far.returncode == 0, near.stderr + far.stderr
    near, far = json.loads(near.stdout), json.loads(far.stdout)
    assert near["tracking_error_m"] == 0.0 and far["tracking_error_m"] == 0.5
    assert far["rms_m"] > near["rms_m"]
    assert json.loads(tracking(0.5, "--seed", 0).stdout)["rms_m"] == far["rms_m"]
    bad = tracking(-0.1)
    assert bad.returncode == 2 and "--tracking-error-m is -0.1" in bad.stderr


def test_eval_with_the_eight_symmetries(trained, dataset):
    out, _, _ = trained
    args = ["--model", out, "--data", dataset, "--json", "--limit", 8]
    one = rosrun("rope_learning_py", "eval_perception", *args)
    eight = rosrun("rope_learning_py", "eval_perception", *args, "--symmetries", 8)
    assert one.returncode == 0 and eight.returncode == 0, one.stderr + eight.stderr
    one, eight = json.loads(one.stdout), json.loads(eight.stdout)
    assert one["symmetries"] == 1 and eight["symmetries"] == 8 and eight["images"] == 8
    # A tiny network is far from equivariant: the median of its 8 answers is another estimate.
    assert eight["rms_m"] != one["rms_m"] and eight["rms_m"] > 0
    bad = rosrun("rope_learning_py", "eval_perception", *args, "--symmetries", 4)
    assert bad.returncode == 2 and "--symmetries: invalid choice: 4" in bad.stderr


def test_eval_tracking_compares_checkpoints_with_the_given_chain(trained, dataset, tmp_path):
    out, _, _ = trained
    plot = tmp_path / "tracking" / "tracking.png"
    args = ["--model", f"tiny={out}", "--data", dataset, "--errors-m", 0, 0.05]
    result = rosrun("rope_learning_py", "eval_tracking", *args, "--out", plot.parent, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["images"] == 24 and set(report["results"]) == {"tiny", "given chain"}
    given = report["results"]["given chain"]
    assert [r["error_m"] for r in given] == [0, 0.05]
    # The exact chain, interpolated, is off only by the rope's curvature between its 9 points.
    assert 0 < given[0]["rms_m"] < 0.02 < given[1]["rms_m"]
    assert plot.stat().st_size > 0
    bad = rosrun("rope_learning_py", "eval_tracking", *args[:4], "--errors-m", -0.01)
    assert bad.returncode == 2 and "--errors-m has [-0.01]" in bad.stderr


def test_estimate_image_on_a_non_square_image(trained, tmp_path):
    out, _, _ = trained
    image = np.full((300, 420, 3), 255, np.uint8)
    cv2.line(image, (40, 150), (380, 120), (0, 0, 255), 6)  # BGR red
    path = tmp_path / "photo.png"
    cv2.imwrite(str(path), image)
    result = rosrun(
        "rope_learning_py",
        "estimate_image",
        "--model",
        out,
        "--image",
        path,
        "--out",
        tmp_path / "est",
        "--json",
    )
    assert result.returncode == 0, result.stderr
    estimate = json.loads((tmp_path / "est" / "state.json").read_text())
    assert json.loads(result.stdout) == estimate
    assert np.asarray(estimate["points_px"]).shape == (65, 2) and estimate["symmetries"] == 1
    args = ["--model", out, "--image", path, "--out", tmp_path / "est8"]
    eight = rosrun("rope_learning_py", "estimate_image", *args, "--symmetries", 8)
    assert eight.returncode == 0, eight.stderr
    estimate8 = json.loads((tmp_path / "est8" / "state.json").read_text())
    assert estimate8["symmetries"] == 8 and np.isfinite(estimate8["points_px"]).all()
    assert np.asarray(estimate["points_m"]).shape == (65, 2)
    assert estimate["image_size"] == [420, 300]
    assert (tmp_path / "est" / "overlay.png").stat().st_size > 1000
    # --refine: on the network's 224 x 224 input (default) and on the input image itself.
    for where in ("network", "input"):
        refined = rosrun(
            "rope_learning_py",
            "estimate_image",
            "--model",
            out,
            "--image",
            path,
            "--out",
            tmp_path / f"refined_{where}",
            "--refine",
            "--refine-at",
            where,
            "--refine-iterations",
            5,
        )
        assert refined.returncode == 0, refined.stderr
        estimate = json.loads((tmp_path / f"refined_{where}" / "state.json").read_text())
        points = np.asarray(estimate["points_px"])
        assert points.shape == (65, 2) and np.isfinite(points).all()
        assert np.asarray(estimate["network_points_px"]).shape == (65, 2)
        assert estimate["refine"]["iterations"] >= 1
        # Both in the input image's pixels: inside the 420 x 300 image give or take the band.
        assert (points > -40).all() and (points[:, 0] < 460).all() and (points[:, 1] < 340).all()
    missing = rosrun(
        "rope_learning_py",
        "estimate_image",
        "--model",
        out,
        "--image",
        tmp_path / "none.png",
        "--out",
        tmp_path / "x",
    )
    assert missing.returncode == 1 and "cannot be read" in missing.stderr


def test_bench_prints_one_json_line(trained, tmp_path):
    checkpoint = str(trained[0])
    result = rosrun(
        "rope_learning_py",
        "bench_perception",
        "--presets",
        "cpu",
        "--batches",
        "1,2",
        "--model",
        checkpoint,
        "--min-seconds",
        0,
        "--json",
    )
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout.strip())
    cases = {
        (c.get("checkpoint"), c["kind"], c["batch"]): c["ms_per_frame"] for c in summary["cases"]
    }
    assert set(cases) == {
        (None, "coarse_to_fine", 1),
        (None, "coarse_to_fine", 2),
        (None, "direct", 1),
        (None, "direct", 2),
        (checkpoint, "coarse_to_fine", 1),
        (checkpoint, "coarse_to_fine", 2),
    }
    assert all(ms > 0 for ms in cases.values())
    bad = rosrun("rope_learning_py", "bench_perception", "--presets", "gpu")
    assert bad.returncode == 2 and "'gpu'" in bad.stderr
    missing = rosrun("rope_learning_py", "bench_perception", "--model", tmp_path / "no.pt")
    assert missing.returncode == 2 and "no.pt" in missing.stderr


def test_bench_times_training_steps_of_configs_side_by_side(tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text(TINY_CONFIG)
    halved = tmp_path / "halved.yaml"
    halved.write_text(
        TINY_CONFIG.replace("batch_size: 8", "batch_size: 4\n  aux_weight: 0.05").replace(
            "preset: cpu", "preset: cpu\n  aux_head: true"
        )
    )
    args = ["--train-config", small, "--train-config", halved, "--steps", 1, "--rounds", 2]
    result = rosrun("rope_learning_py", "bench_perception", *args, "--json")
    assert result.returncode == 0, result.stderr
    first, second = json.loads(result.stdout.strip())["training"]
    assert (first["batch"], second["batch"]) == (8, 4)
    assert first["ratio_to_first"] == 1.0 and second["ratio_to_first"] > 0
    assert len(first["rounds_s_per_step"]) == 2 and min(first["rounds_s_per_step"]) > 0
    assert second["ms_per_image"] == pytest.approx(1000 * second["s_per_step"] / 4)
    bad = tmp_path / "bad.yaml"
    bad.write_text("training:\n  batch_size: 4\n  colour: red\n")
    refused = rosrun("rope_learning_py", "bench_perception", "--train-config", bad)
    assert refused.returncode == 2 and "colour" in refused.stderr


def test_export_takes_the_run_folder_and_ships_checkpoint_card_and_curves(trained, tmp_path):
    from rope_learning.perception.inference import load_perception_model  # noqa: PLC0415

    out, _, _ = trained
    args = ["--kind", "perception", "--model", out.parent, "--out", tmp_path / "models"]
    result = rosrun("rope_learning_py", "export_checkpoint", *args, "--name", "tiny", "--json")
    assert result.returncode == 0, result.stderr
    written = json.loads(result.stdout)["written"]
    shipped = tmp_path / "models" / "tiny.pt"
    assert written == [
        str(shipped),
        str(shipped.with_suffix(".json")),
        str(shipped.with_suffix(".png")),
    ]
    assert "optimizer" not in torch.load(shipped, weights_only=True)
    assert json.loads(shipped.with_suffix(".json").read_text())["checkpoint"] == "tiny.pt"
    load_perception_model(shipped)
    bad = rosrun("rope_learning_py", "export_checkpoint", *args, "--name", "a/b")
    assert bad.returncode == 2 and "--name is 'a/b'" in bad.stderr
    missing = [*args[:2], "--model", tmp_path / "none", *args[4:], "--name", "x"]
    gone = rosrun("rope_learning_py", "export_checkpoint", *missing)
    assert gone.returncode == 1 and "none" in gone.stderr
