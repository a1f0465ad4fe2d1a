"""estimate_image, bench_perception and export_checkpoint end to end on the tiny network of
conftest.py: any image size, JSON lines, shipping a run, and errors with a non-zero exit."""

import json

import cv2
import numpy as np
import pytest
import torch

from rope_common.testing import rosrun


def test_estimate_image_on_a_non_square_image(perception_run, tmp_path):
    out, _, _ = perception_run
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


def test_bench_prints_one_json_line(perception_run, tmp_path):
    checkpoint = str(perception_run[0])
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


def test_bench_times_training_steps_of_configs_side_by_side(tiny_config, tmp_path):
    small = tmp_path / "small.yaml"
    small.write_text(tiny_config)
    halved = tmp_path / "halved.yaml"
    halved.write_text(
        tiny_config.replace("batch_size: 8", "batch_size: 4\n  aux_weight: 0.05").replace(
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


def test_export_takes_the_run_folder_and_ships_checkpoint_card_and_curves(perception_run, tmp_path):
    from rope_learning.perception.inference import load_perception_model  # noqa: PLC0415

    out, _, _ = perception_run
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
    # --trace-decoder: only for dense models, and only a decoder their head can use.
    not_dense = rosrun(
        "rope_learning_py", "export_checkpoint", *args, "--name", "t", "--trace-decoder", "walk"
    )
    assert not_dense.returncode == 1 and "not dense" in not_dense.stderr


def test_export_sets_a_dense_models_decoder(tmp_path):
    from rope_learning.perception.dense import DenseNet  # noqa: PLC0415
    from rope_learning.perception.inference import (  # noqa: PLC0415
        CHECKPOINT_KIND,
        load_perception_model,
    )
    from rope_learning.perception.model import perception_config  # noqa: PLC0415
    from rope_learning.training.checkpoints import save_checkpoint  # noqa: PLC0415

    for head in ("both", "trace"):
        config = perception_config("dense", "cpu", dense_head=head, widths=[4, 4, 8, 8, 8])
        save_checkpoint(tmp_path / f"{head}.pt", CHECKPOINT_KIND, config, DenseNet(config))
    common = ["--kind", "perception", "--out", tmp_path / "models", "--trace-decoder", "seeded"]
    result = rosrun(
        "rope_learning_py",
        "export_checkpoint",
        "--model",
        tmp_path / "both.pt",
        *common,
        "--name",
        "d",
    )
    assert result.returncode == 0, result.stderr
    model, payload = load_perception_model(tmp_path / "models" / "d.pt")
    assert payload["config"]["trace_decoder"] == "seeded" and model.head == "both"
    refused = rosrun(
        "rope_learning_py",
        "export_checkpoint",
        "--model",
        tmp_path / "trace.pt",
        *common,
        "--name",
        "e",
    )
    assert refused.returncode == 1 and "needs dense_head 'both'" in refused.stderr
    assert not (tmp_path / "models" / "e.pt").exists()
