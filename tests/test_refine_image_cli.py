"""The refine_image CLI (rope_estimator_cpp) on an image file: any size, the JSON in and out, and
bad input answered with a message and a non-zero exit."""

import json

import cv2
import numpy as np
import pytest
import torch

from rope_common.testing import rosrun
from rope_learning.image_loss.loss import segment_distance2


def run(*args):
    return rosrun("rope_estimator_cpp", "refine_image", *args, timeout=120)


def make_case(tmp_path):
    s = np.linspace(0, 1, 400)
    truth = np.stack([300 * (0.15 + 0.7 * s), 200 * (0.5 + 0.15 * np.sin(2 * np.pi * s))], 1)
    image = np.full((200, 300, 3), 30, np.uint8)  # a green tube on black, 300 x 200
    cv2.polylines(
        image, [np.round(truth * 16).astype(np.int32)], False, (40, 200, 60), 5, cv2.LINE_AA, 4
    )
    cv2.imwrite(str(tmp_path / "rope.png"), image)
    init = truth[::40] + np.array([3.0, -3.0])  # 10 points, 4 px off
    (tmp_path / "init.json").write_text(json.dumps({"points_px": init.tolist()}))
    return truth


def distance_to(points, polyline):
    """Each point's distance (pixels) to the polyline."""
    p, line = torch.as_tensor(points)[:, None], torch.as_tensor(polyline)
    return segment_distance2(p, line[None, :-1], line[None, 1:]).amin(1).sqrt().numpy()


def test_refines_a_few_points_into_65_on_the_rope(tmp_path):
    truth = make_case(tmp_path)
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "init.json",
        "--out",
        tmp_path / "out.json",
    )
    assert result.returncode == 0, result.stderr
    out = json.loads((tmp_path / "out.json").read_text())
    points = np.array(out["points_px"])
    assert points.shape == (65, 2)
    assert out["image_size"] == [300, 200]
    assert len(out["loss"]) >= out["iterations"] and out["wall_ms"] > 0
    assert min(out["loss"]) < out["loss"][0]
    init = np.array(json.loads((tmp_path / "init.json").read_text())["points_px"])
    before = distance_to(
        np.array([np.interp(np.linspace(0, 9, 65), np.arange(10), init[:, k]) for k in (0, 1)]).T,
        truth,
    ).mean()
    after = distance_to(points, truth).mean()
    assert after < 1.5 and after < 0.5 * before, (before, after)  # onto the 5 px wide tube


def test_init_points_on_the_command_line_give_the_init_files_result(tmp_path):
    """--init-points "X,Y X,Y ..." is the start of an --init file without the file; the result
    says its final loss; malformed points exit 2 naming the part."""
    make_case(tmp_path)
    init = json.loads((tmp_path / "init.json").read_text())["points_px"]
    text = " ".join(f"{x:.6f},{y:.6f}" for x, y in init)
    (tmp_path / "init6.json").write_text(
        json.dumps({"points_px": [[float(f"{x:.6f}"), float(f"{y:.6f}")] for x, y in init]})
    )
    common = ["--image", tmp_path / "rope.png"]
    by_file = run(*common, "--init", tmp_path / "init6.json", "--out", tmp_path / "a.json")
    inline = run(*common, "--init-points", text, "--out", tmp_path / "b.json")
    assert by_file.returncode == 0 and inline.returncode == 0, by_file.stderr + inline.stderr
    a, b = (json.loads((tmp_path / n).read_text()) for n in ("a.json", "b.json"))
    assert a["points_px"] == b["points_px"] and a["final_loss"] == b["final_loss"]
    assert b["final_loss"] == b["loss"][-1]
    for bad, message in [
        ("10,20", "has 1 point(s)"),
        ("10,20 30", "'30' is not X,Y"),
        ("10,20 3x,4", "'3x,4' is not X,Y"),
        ("10,20 nan,4", "'nan,4' is not X,Y"),
        ("10,20 1,2,3", "'1,2,3' is not X,Y"),
    ]:
        done = run(*common, "--init-points", bad, "--out", tmp_path / "c.json")
        assert done.returncode == 2 and message in done.stderr, (bad, done.stderr)


def test_bad_input_exits_non_zero_with_the_reason(tmp_path):
    make_case(tmp_path)
    (tmp_path / "one.json").write_text(json.dumps({"points_px": [[1, 2]]}))
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "one.json",
        "--out",
        tmp_path / "o.json",
    )
    assert result.returncode == 1 and "points_px has 1 points, expected at least 2" in result.stderr
    (tmp_path / "nan.json").write_text('{"points_px": [[1, 2], [NaN, 3]]}')
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "nan.json",
        "--out",
        tmp_path / "o.json",
    )
    assert result.returncode == 1 and "nan.json" in result.stderr
    result = run(
        "--image",
        tmp_path / "missing.png",
        "--init",
        tmp_path / "init.json",
        "--out",
        tmp_path / "o.json",
    )
    assert result.returncode == 1 and "cannot read the image" in result.stderr
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--loss",
        "l1",
        "--init",
        tmp_path / "init.json",
        "--out",
        tmp_path / "o.json",
    )
    assert result.returncode == 2 and "--loss is 'l1'" in result.stderr


def test_eval_refine_on_generated_renders():
    """eval_refine end to end on 3 real generate_dataset renders: one JSON line, the refined
    states closer to the truth than their 1-2 cm starts, and --rigid-iterations 0 passed on."""
    command = ["rope_estimator_cpp", "eval_refine", "--frames", "3", "--json"]
    done = rosrun(*command)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["frames"] == 3 and result["domain"] == "plain"
    assert 0.01 <= result["deviation_before_m"] <= 0.02
    assert result["deviation_after_m"] < 0.5 * result["deviation_before_m"]
    flat = rosrun(*command, "--rigid-iterations", "0")
    assert flat.returncode == 0, flat.stderr
    # Without the rigid stage the shift along the rope stays (seeded frames: the same each run).
    without = json.loads(flat.stdout.strip().splitlines()[-1])
    assert without["deviation_after_m"] > 2 * result["deviation_after_m"]


def test_eval_refine_photos_on_a_masked_photo(tmp_path):
    """eval_refine_photos on a folder of one photo and its mask: 4 points clicked 6 px off the
    mask's centre line, refined onto it (closer, no failure, no zigzag), per_photo.csv and the
    overlays written; a split or a folder without images exits 1 with the reason."""
    s = np.linspace(0, 1, 400)
    truth = np.stack([400 * (0.1 + 0.8 * s), 300 * (0.5 + 0.25 * np.sin(2 * np.pi * s))], 1)
    image = np.full((300, 400, 3), 20, np.uint8)
    cv2.polylines(
        image, [np.round(truth * 16).astype(np.int32)], False, (60, 60, 230), 9, cv2.LINE_AA, 4
    )
    mask = np.zeros((300, 400), np.uint8)
    cv2.polylines(mask, [np.round(truth).astype(np.int32)], False, 255, 9)
    (tmp_path / "data" / "images").mkdir(parents=True)
    (tmp_path / "data" / "masks").mkdir()
    cv2.imwrite(str(tmp_path / "data" / "images" / "img0.jpg"), image)
    cv2.imwrite(str(tmp_path / "data" / "masks" / "img0.png"), mask)

    def evaluate(*extra):
        done = rosrun(
            "rope_estimator_cpp", "eval_refine_photos", "--data", tmp_path / "data", "--points", 4,
            "--json", *extra,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        return json.loads(done.stdout.strip().splitlines()[-1])

    result = evaluate("--out", tmp_path / "out")
    assert result["photos"] == 1 and result["noise_px"] == 6.0 and result["split"] == "all"
    assert result["median_px_after"] < 1.5 < result["median_px_before"]
    assert result["better_share"] == 1.0 and result["failures_after"] == 0
    assert result["precision_after"] > 0.9 and result["coverage_after"] > 0.8
    assert result["zigzag_after"] < 0.05
    assert result["width_ratio_median"] == pytest.approx(1.0, abs=0.25)
    given = evaluate("--given-width", "--refine-args", "--finish-iterations 0")
    assert given["given_width"] and given["refine_args"] == "--finish-iterations 0"
    assert given["median_px_after"] < 1.5
    assert (tmp_path / "out" / "per_photo.csv").read_text().count("\n") == 2
    for label in ("best", "median", "worst"):
        assert (tmp_path / "out" / f"overlay_{label}_img0_gmm.png").exists()
    held_out = rosrun(
        "rope_estimator_cpp", "eval_refine_photos", "--data", tmp_path / "data", "--split",
        "held-out", timeout=60,
    )  # fmt: skip
    assert held_out.returncode == 1 and "of split held-out" in held_out.stderr
    (tmp_path / "empty").mkdir()
    empty = rosrun(
        "rope_estimator_cpp", "eval_refine_photos", "--data", tmp_path / "empty", timeout=60
    )
    assert empty.returncode == 1 and "no images/img*.jpg" in empty.stderr


def test_the_rope_width_is_measured_and_scale_flags_checked(tmp_path):
    """The result says the width refine_image measured (the 5 px tube) and the scale it worked
    at; --scale off refines in the image's pixels; bad scale flags exit 2 naming the flag."""
    make_case(tmp_path)
    common = ["--image", tmp_path / "rope.png", "--init", tmp_path / "init.json"]
    done = run(*common, "--out", tmp_path / "a.json")
    assert done.returncode == 0, done.stderr
    out = json.loads((tmp_path / "a.json").read_text())
    assert out["width_measured"] and 4.0 < out["width_px"] < 8.0, out["width_px"]
    ratio = out["width_px"] / 4.0  # scaled from 1.5 times the 4 px the values are tuned for
    assert out["scale"] == pytest.approx(ratio if ratio >= 1.5 else 1.0)
    assert out["pyramid_level"] == 0
    off = run(*common, "--scale", "off", "--out", tmp_path / "b.json")
    assert off.returncode == 0, off.stderr
    out = json.loads((tmp_path / "b.json").read_text())
    assert out["width_px"] is None and out["scale"] == 1.0
    for flag, value, message in [
        ("--scale", "big", "--scale is 'big', expected auto or off"),
        ("--width-px", "-3", "--width-px is -3"),
        ("--finish-iterations", "-1", "--finish-iterations is -1"),
        ("--min-bend-radius", "-1", "--min-bend-radius is -1"),
    ]:
        bad = run(*common, flag, value, "--out", tmp_path / "c.json")
        assert bad.returncode == 2 and message in bad.stderr, (flag, bad.stderr)


def test_several_starts_keep_the_one_on_the_rope_and_keep_points_needs_65(tmp_path):
    truth = make_case(tmp_path)
    on = truth[::6][:65] + np.array([2.0, -2.0])
    off = on + np.array([0.0, 60.0])  # beside the rope, on the background
    for name, points in (("on", on), ("off", off)):
        (tmp_path / f"{name}.json").write_text(json.dumps({"points_px": points.tolist()}))
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "off.json",
        "--init",
        tmp_path / "on.json",
        "--keep-points",
        "--slide",
        5,
        "--out",
        tmp_path / "out.json",
    )
    assert result.returncode == 0, result.stderr
    out = json.loads((tmp_path / "out.json").read_text())
    assert out["best"] == 1 and len(out["score"]) == 2 and len(out["candidates"]) == 2
    assert out["score"][1] < out["score"][0]
    assert distance_to(np.array(out["points_px"]), truth).mean() < 1.5
    assert abs(out["slide_px"]) <= 5
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "init.json",
        "--keep-points",
        "--out",
        tmp_path / "out.json",
    )
    assert result.returncode == 1
    assert "points_px has 10 points; --keep-points needs 65" in result.stderr
    result = run(
        "--image",
        tmp_path / "rope.png",
        "--init",
        tmp_path / "init.json",
        "--slide",
        -1,
        "--out",
        tmp_path / "out.json",
    )
    assert result.returncode == 2 and "--slide is -1" in result.stderr
