"""Data-parallel training under torchrun on the CPU (gloo, 2 processes): each training tool ends a
few steps with the weights of one process trained on the same global batches with the same seed
(to 1e-5); a run killed under torchrun and started again ends with the weights of one never
interrupted; a run resumes on another world size.

The perception configs here have no batch norm: torch's own float32 batch norm on the CPU is off
by up to 1e-3 of a channel's values where its mean is large against its spread, and Adam turns
such differences into steps of the learning rate, so a single process with batch norm is not a
reference to 1e-5. The synchronised batch norm that several processes use is checked on its own
in float64 against the one of a single process (test_synced_batch_norm_is_the_whole_batchs)."""

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest
import torch

TORCHRUN = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2"]
SOURCES = pathlib.Path(__file__).resolve().parents[1] / "src"


def tool(name, *args, processes=1):
    """``rosrun rope_learning_py NAME ARGS`` in one process or under torchrun."""
    command = ["rosrun", "rope_learning_py", name, *map(str, args)]
    if processes > 1:
        command = [*TORCHRUN, "--no-python", *command]
    return command


def run(command):
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-4000:]
    return done


def weights(folder):
    return torch.load(pathlib.Path(folder) / "checkpoint.pt", weights_only=True)


def assert_same_weights(a, b, tolerance=1e-5):
    first, second = weights(a), weights(b)
    assert first["epoch"] == second["epoch"]
    assert first["state_dict"].keys() == second["state_dict"].keys()
    for name, weight in first["state_dict"].items():
        difference = (weight.double() - second["state_dict"][name].double()).abs().max().item()
        assert difference <= tolerance, f"{name} differs by {difference}"
    return first, second


DYNAMICS = (
    "--hidden",
    8,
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
def dynamics_data(tmp_path_factory, make_dataset):
    out = tmp_path_factory.mktemp("ddp_dynamics") / "tiny.h5"
    return make_dataset(out, "dynamics", 4, 9, "--shard-size", 2, "--no-images", steps=6)


@pytest.fixture(scope="module")
def plain_net(tmp_path_factory, perception_data, tiny_config):
    """A tiny coarse-to-fine network without batch norm (conftest's tiny one otherwise), and its
    config."""
    folder = tmp_path_factory.mktemp("ddp_perception")
    config = folder / "no_batch_norm.yaml"
    config.write_text(tiny_config.replace("model:\n", "model:\n  batch_norm: false\n", 1))
    run(
        tool(
            "train_perception",
            "--config",
            config,
            "--data",
            perception_data,
            "--epochs",
            1,
            "--out",
            folder / "net",
            "--threads",
            1,
            "--quiet",
        )
    )
    return folder / "net" / "checkpoint.pt", config


def test_train_dynamics_on_two_processes_gives_one_process_weights(dynamics_data, tmp_path):
    common = ("--data", dynamics_data, "--epochs", 2, "--steps-per-epoch", 5, *DYNAMICS)
    run(tool("train_dynamics", *common, "--out", tmp_path / "one"))
    two = run(tool("train_dynamics", *common, "--out", tmp_path / "two", processes=2))
    assert two.stdout.count("epoch 2/2") == 1  # rank 0 alone logs
    one, two = assert_same_weights(tmp_path / "one", tmp_path / "two")
    losses = [[h["train_loss"] for h in run["history"]] for run in (one, two)]
    assert losses[0] == pytest.approx(losses[1], rel=1e-6)
    assert (tmp_path / "two" / "card.json").is_file()


def test_train_perception_on_two_processes_gives_one_process_weights(
    perception_data, plain_net, tmp_path
):
    _, config = plain_net
    common = ("--config", config, "--data", perception_data, "--epochs", 2, "--threads", 1)
    run(tool("train_perception", *common, "--quiet", "--out", tmp_path / "one"))
    run(tool("train_perception", *common, "--quiet", "--out", tmp_path / "two", processes=2))
    one, two = assert_same_weights(tmp_path / "one", tmp_path / "two")
    assert one["history"][-1]["val_rms_m"] == pytest.approx(two["history"][-1]["val_rms_m"])


def test_finetune_on_two_processes_then_resumed_on_one(plain_net, make_dataset, tmp_path):
    net, _ = plain_net
    sequences = make_dataset(tmp_path / "real.h5", "dynamics", 3, 11, "--domain", "real", steps=3)
    common = (
        "--model",
        net,
        "--sequences",
        sequences,
        "--pairs-per-batch",
        3,
        "--quantile",
        0.5,
        "--learning-rate",
        1e-4,
        "--threads",
        1,
        "--quiet",
    )
    run(tool("finetune_perception", *common, "--epochs", 1, "--out", tmp_path / "one"))
    run(tool("finetune_perception", *common, "--epochs", 1, "--out", tmp_path / "two", processes=2))
    one, two = assert_same_weights(tmp_path / "one", tmp_path / "two")
    for key in ("effective", "below", "temporal"):
        assert one["history"][0][key] == two["history"][0][key], key
    # The two-process run goes on in one process for a second epoch, as the one-process run does.
    for folder in ("one", "two"):
        again = run(tool("finetune_perception", *common, "--epochs", 2, "--out", tmp_path / folder))
        assert "resuming" in again.stdout
    assert_same_weights(tmp_path / "one", tmp_path / "two")


def test_killed_under_torchrun_then_started_again_continues(dynamics_data, tmp_path):
    common = ("--data", dynamics_data, "--epochs", 3, "--steps-per-epoch", 150, *DYNAMICS)
    # Over 450 steps rounding differences between the world sizes grow (to 1e-2 here), so the
    # reference is a two-process run that was never interrupted, and the weights are the same
    # bit for bit.
    run(tool("train_dynamics", *common, "--out", tmp_path / "whole", processes=2))
    killed = tmp_path / "killed"
    checkpoint = killed / "checkpoint.pt"
    process = subprocess.Popen(
        tool("train_dynamics", *common, "--out", killed, processes=2),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 300
    while not checkpoint.exists() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.02)
    assert checkpoint.exists(), "the first epoch's checkpoint never appeared"
    time.sleep(0.3)  # into the second epoch
    # As a batch system stops a job: torchrun, given SIGTERM, stops its workers and exits.
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=60) != 0
    killed_at = torch.load(checkpoint, weights_only=True)["epoch"]
    assert killed_at < 3, f"killed after epoch {killed_at}: the run had finished"

    again = run(tool("train_dynamics", *common, "--out", killed, processes=2))
    assert f"after epoch {killed_at} of 3" in again.stdout
    assert_same_weights(tmp_path / "whole", killed, tolerance=0.0)


SYNCED_BATCH_NORM = """
import sys
import torch
from torch import nn
from rope_learning.training import distributed

world, _ = distributed.setup("cpu")
torch.set_default_dtype(torch.float64)
torch.manual_seed(0)
net = nn.Sequential(nn.Conv2d(3, 4, 3), nn.BatchNorm2d(4), nn.ReLU(), nn.Flatten(),
                    nn.Linear(4 * 6 * 6, 2), nn.BatchNorm1d(2))
images = torch.randn(6, 3, 8, 8, generator=torch.Generator().manual_seed(1)) * 3 + 5
loss = lambda model, x: (model(x) * torch.arange(2.0)).pow(2).mean()
step = world.wrap(distributed.LossModule(net, loss))
rows = world.rows(len(images)) if world.active else torch.arange(len(images))
value = step(images[rows])
(value * world.share(len(rows), len(images)) if world.active else value).backward()
if world.main:
    torch.save({"grads": {k: p.grad for k, p in net.named_parameters()},
                "buffers": dict(net.named_buffers())}, sys.argv[1])
distributed.teardown()
# At the interpreter's exit after this script, one process in four or five aborted inside gloo
# ("terminate called without an active exception", no Python frame), with or without a barrier
# before the teardown and with the wrapper freed first: end here, the results written.
sys.stdout.flush()
sys.stderr.flush()
import os
os._exit(0)
"""


@pytest.mark.unit
def test_synced_batch_norm_is_the_whole_batchs(tmp_path):
    script = tmp_path / "synced.py"
    script.write_text(SYNCED_BATCH_NORM)
    env = {**os.environ, "PYTHONPATH": f"{SOURCES}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    for command, out in (
        ([sys.executable, str(script)], "one.pt"),
        ([*TORCHRUN, str(script)], "two.pt"),  # rows 0, 2, 4 and 1, 3, 5: uneven per channel
    ):
        done = subprocess.run(
            [*command, str(tmp_path / out)], capture_output=True, text=True, env=env, timeout=300
        )
        assert done.returncode == 0, done.stderr[-3000:]
    one, two = (torch.load(tmp_path / name, weights_only=True) for name in ("one.pt", "two.pt"))
    for name, grad in one["grads"].items():
        assert torch.allclose(grad, two["grads"][name], rtol=1e-9, atol=1e-12), name
    for name, buffer in one["buffers"].items():
        assert torch.allclose(buffer.double(), two["buffers"][name].double(), rtol=1e-9), name


def test_prefetching_and_bf16_training(perception_data, plain_net, tmp_path):
    """--prefetch (batches made by a background thread) trains the very same weights; --amp bf16
    trains with finite losses, and a resume with the other precision is refused."""
    _, config = plain_net
    common = ("--config", config, "--data", perception_data, "--epochs", 1, "--threads", 1)
    for folder, extra in (("inline", ()), ("prefetch", ("--prefetch", 2))):
        run(tool("train_perception", *common, *extra, "--quiet", "--out", tmp_path / folder))
    assert_same_weights(tmp_path / "inline", tmp_path / "prefetch", tolerance=0.0)
    run(tool("train_perception", *common, "--amp", "bf16", "--quiet", "--out", tmp_path / "bf16"))
    history = weights(tmp_path / "bf16")["history"]
    assert all(torch.isfinite(torch.tensor(h["train_loss"])) for h in history)
    other = subprocess.run(
        tool("train_perception", *common, "--epochs", 1, "--quiet", "--out", tmp_path / "bf16"),
        capture_output=True,
        text=True,
    )
    assert other.returncode == 1 and "'amp': 'bf16'" in other.stderr, other.stderr
