"""rope_shape_report through rosrun, on dynamics files the generator writes: a real simulated
sequence stays smooth, a hand-made crumpled one is reported as crumpled, bad input is refused."""

import json
import subprocess

import h5py
import pytest


def rosrun(*args):
    return subprocess.run(
        ["rosrun", "panda_bullet_sim", *args], capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    path = tmp_path_factory.mktemp("shape") / "dynamics.h5"
    done = rosrun(
        "generate_dataset",
        "--kind",
        "dynamics",
        "--count",
        "2",
        "--steps",
        "20",
        "--no-images",
        "--seed",
        "3",
        "--out",
        str(path),
    )
    assert done.returncode == 0, done.stderr
    return path


def test_simulated_ropes_stay_smooth_and_a_crumpled_one_does_not(simulated, tmp_path):
    crumpled = tmp_path / "crumpled.h5"
    with h5py.File(simulated, "r") as f:
        states = f["states"][()]
        lengths = f["rope_length_m"][()]
    zigzag = states.copy()
    zigzag[:, -1, 1::2] += 0.02  # every other point of the last state pushed aside
    with h5py.File(crumpled, "w") as f:
        f["states"] = zigzag
        f["rope_length_m"] = lengths
    sheet = tmp_path / "sheet.png"
    done = rosrun(
        "rope_shape_report",
        "--data",
        f"sim={simulated}",
        "--data",
        f"zigzag={crumpled}",
        "--steps",
        "0,10,20",
        "--sheet",
        str(sheet),
        "--json",
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    sim, zig = report["datasets"]
    assert sim["name"] == "sim" and zig["name"] == "zigzag"
    assert max(sim["kink_share"].values()) <= 0.05
    assert sim["max_length_change"] < 0.02
    assert zig["kink_share"]["20"] > 0.5
    assert zig["kink_share"]["0"] == sim["kink_share"]["0"]
    assert sheet.stat().st_size > 10_000


def test_bad_input_is_refused_with_a_message(simulated, tmp_path):
    done = rosrun("rope_shape_report", "--data", str(simulated), "--steps", "0,50")
    assert done.returncode == 1
    assert "step 50" in done.stderr
    done = rosrun("rope_shape_report", "--data", str(tmp_path / "missing.h5"))
    assert done.returncode == 1
    done = rosrun("rope_shape_report", "--data", str(simulated), "--threshold-deg", "200")
    assert done.returncode == 2
    assert "--threshold-deg is 200" in done.stderr
