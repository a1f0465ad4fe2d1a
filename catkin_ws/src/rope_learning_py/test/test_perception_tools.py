"""train_perception, eval_perception, estimate_image and bench_perception end to end on a tiny
perception_data made by the real simulator (generate_dataset): files, cards, resume, JSON lines, and
errors with a non-zero exit."""

import json
import math

import numpy as np
import pytest
import torch

from rope_common.testing import rosrun


def test_channels_last_training_gives_the_same_run(perception_data, tmp_path):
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
        metrics[layout] = train_perception(
            config, options, perception_data, out, progress=False, log=str
        )
        load_perception_model(out)
    for key in ("train_loss", "val_rms_m", "train_rms_m"):
        assert metrics[True][key] == pytest.approx(metrics[False][key], rel=1e-3), key


def test_distance_loss_and_aux_head_train_and_bad_values_are_refused(perception_data, tmp_path):
    """A tiny run with the distance loss and the auxiliary head: finite losses, a checkpoint
    that loads; point_loss of another name and aux_weight without aux_head are refused."""
    from rope_learning.perception.inference import load_perception_model
    from rope_learning.perception.model import perception_config  # noqa: PLC0415
    from rope_learning.perception.training import PerceptionTrainOptions, train_perception

    tiny = {"widths": [4, 4, 8, 8, 8], "coarse_hidden": [32], "refine_hidden": [16]}
    config = perception_config("coarse_to_fine", "cpu", aux_head=True, **tiny)
    options = PerceptionTrainOptions(epochs=1, batch_size=8, point_loss="distance", aux_weight=1.0)
    out = tmp_path / "aux.pt"
    metrics = train_perception(config, options, perception_data, out, progress=False, log=str)
    assert np.isfinite(metrics["train_loss"]) and metrics["train_loss"] > 0
    model, _ = load_perception_model(out)
    assert model.aux_head is not None
    with pytest.raises(ValueError, match="point_loss is 'cubic'"):
        train_perception(
            config,
            PerceptionTrainOptions(epochs=1, point_loss="cubic"),
            perception_data,
            tmp_path / "bad.pt",
            progress=False,
            log=str,
        )
    plain = perception_config("coarse_to_fine", "cpu", **tiny)
    with pytest.raises(ValueError, match="aux_weight is 1.0, but the model has no aux_head"):
        train_perception(
            plain, options, perception_data, tmp_path / "bad.pt", progress=False, log=str
        )


def test_training_writes_checkpoint_curves_and_card_and_resumes(
    perception_run, perception_data, train_tool
):
    out, config, result = perception_run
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
    again = train_tool(config, perception_data, out.parent)
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stdout and "finished all 2 epochs" in again.stdout
    refused = train_tool(config, perception_data, out.parent, "--learning-rate", 0.01)
    assert refused.returncode == 1 and "remove the file or pass another --out" in refused.stderr
    summary = train_tool(config, perception_data, out.parent, "--json")
    assert summary.returncode == 0, summary.stderr
    assert json.loads(summary.stdout)["epoch"] == 2  # one line: the final metrics


def test_training_errors_exit_1_with_the_reason(perception_data, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("training:\n  epochs: 1\n  colour: red\n")
    result = rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        bad,
        "--data",
        perception_data,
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


def test_eval_prints_one_json_line_and_writes_overlays(perception_run, perception_data, tmp_path):
    out, _, _ = perception_run
    result = rosrun(
        "rope_learning_py",
        "eval_perception",
        "--model",
        out,
        "--data",
        perception_data,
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
    text = rosrun("rope_learning_py", "eval_perception", "--model", out, "--data", perception_data)
    assert text.returncode == 0 and "RMS" in text.stdout and "off the rope" in text.stdout
    assert "true rope crossing itself" in text.stdout
    bad = rosrun(
        "rope_learning_py", "eval_perception", "--model", perception_data, "--data", perception_data
    )
    assert bad.returncode == 1 and "cannot be read" in bad.stderr


def test_eval_measures_the_tracking_mode(perception_run, perception_data):
    out, _, _ = perception_run

    def tracking(error, *extra):
        args = ["--model", out, "--data", perception_data, "--json", "--tracking-error-m", error]
        return rosrun("rope_learning_py", "eval_perception", *args, *extra)

    near, far = tracking(0.0), tracking(0.5)
    assert near.returncode == 0 and far.returncode == 0, near.stderr + far.stderr
    near, far = json.loads(near.stdout), json.loads(far.stdout)
    assert near["tracking_error_m"] == 0.0 and far["tracking_error_m"] == 0.5
    assert far["rms_m"] > near["rms_m"]
    assert json.loads(tracking(0.5, "--seed", 0).stdout)["rms_m"] == far["rms_m"]
    bad = tracking(-0.1)
    assert bad.returncode == 2 and "--tracking-error-m is -0.1" in bad.stderr


def test_eval_with_the_eight_symmetries(perception_run, perception_data):
    out, _, _ = perception_run
    args = ["--model", out, "--data", perception_data, "--json", "--limit", 8]
    one = rosrun("rope_learning_py", "eval_perception", *args)
    eight = rosrun("rope_learning_py", "eval_perception", *args, "--symmetries", 8)
    assert one.returncode == 0 and eight.returncode == 0, one.stderr + eight.stderr
    one, eight = json.loads(one.stdout), json.loads(eight.stdout)
    assert one["symmetries"] == 1 and eight["symmetries"] == 8 and eight["images"] == 8
    # A tiny network is far from equivariant: the median of its 8 answers is another estimate.
    assert eight["rms_m"] != one["rms_m"] and eight["rms_m"] > 0
    bad = rosrun("rope_learning_py", "eval_perception", *args, "--symmetries", 4)
    assert bad.returncode == 2 and "--symmetries: invalid choice: 4" in bad.stderr


def test_eval_tracking_compares_checkpoints_with_the_given_chain(
    perception_run, perception_data, tmp_path
):
    out, _, _ = perception_run
    plot = tmp_path / "tracking" / "tracking.png"
    args = ["--model", f"tiny={out}", "--data", perception_data, "--errors-m", 0, 0.05]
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
