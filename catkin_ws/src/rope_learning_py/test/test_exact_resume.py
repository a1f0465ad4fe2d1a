"""A training run killed with SIGKILL in the middle of an epoch and started again with the same
command ends with exactly the weights of a run never interrupted (same seed, one thread)."""

import os
import signal
import subprocess
import time

import pytest
import torch

ARGS = (
    "--hidden",
    8,
    "--epochs",
    3,
    "--steps-per-epoch",
    150,
    "--batch-size",
    16,
    "--learning-rate",
    0.01,
    "--validation-fraction",
    0.5,
    "--threads",
    1,
    "--quiet",
)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, make_dataset):
    out = tmp_path_factory.mktemp("resume") / "tiny.h5"
    return make_dataset(out, "dynamics", 4, 9, "--shard-size", 2, "--no-images", steps=6)


def command(dataset, run):
    return ["rosrun", "rope_learning_py", "train_dynamics", "--data", str(dataset)] + [
        "--out",
        str(run),
        *map(str, ARGS),
    ]


def test_sigkill_mid_epoch_then_resume_gives_the_same_weights(dataset, tmp_path):
    whole = subprocess.run(command(dataset, tmp_path / "whole"), capture_output=True, text=True)
    assert whole.returncode == 0, whole.stderr

    run = tmp_path / "killed"
    checkpoint = run / "checkpoint.pt"
    process = subprocess.Popen(
        command(dataset, run),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 120
    while not checkpoint.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.02)
    assert checkpoint.exists(), "the first epoch's checkpoint never appeared"
    time.sleep(0.3)  # well into the second epoch
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    killed_at = torch.load(checkpoint, weights_only=True)["epoch"]
    assert killed_at == 1, f"killed after epoch {killed_at}, not in the middle of epoch 2"

    again = subprocess.run(command(dataset, run), capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stdout and "after epoch 1 of 3" in again.stdout
    a = torch.load(tmp_path / "whole" / "checkpoint.pt", weights_only=True)
    b = torch.load(checkpoint, weights_only=True)
    assert a["epoch"] == b["epoch"] == 3
    for name, weight in a["state_dict"].items():
        assert torch.equal(weight, b["state_dict"][name]), name
    assert [h["train_loss"] for h in a["history"]] == [h["train_loss"] for h in b["history"]]
