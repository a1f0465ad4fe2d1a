"""train_dynamics, eval_dynamics and bench_dynamics end to end on a tiny dataset made by the real
simulator (generate_dataset): files, cards, resume, JSON lines, and errors with a non-zero exit."""

import json
import math

import pytest
import torch

from rope_common.testing import rosrun


@pytest.fixture(scope="module")
def dataset(tmp_path_factory, make_dataset):
    out = tmp_path_factory.mktemp("dyn") / "tiny.h5"
    return make_dataset(out, "dynamics", 6, 5, "--shard-size", 3, "--no-images", steps=5)


@pytest.fixture(scope="module")
def trained(dataset, tmp_path_factory):
    out = tmp_path_factory.mktemp("trained") / "tiny" / "checkpoint.pt"
    result = train(dataset, out.parent)
    assert result.returncode == 0, result.stderr
    return out, result


def train(dataset, run, *extra):
    return rosrun(
        "rope_learning_py",
        "train_dynamics",
        "--data",
        dataset,
        "--out",
        run,
        "--hidden",
        8,
        "--epochs",
        3,
        "--steps-per-epoch",
        15,
        "--batch-size",
        16,
        "--learning-rate",
        0.01,
        "--validation-fraction",
        0.5,
        "--quiet",
        *extra,
    )


def test_train_writes_checkpoint_curve_and_card_then_resumes(dataset, trained):
    out, result = trained
    assert "training bilstm on 3 sequences" in result.stdout
    assert out.with_suffix(".png").stat().st_size > 1000
    card = json.loads((out.parent / "card.json").read_text())
    assert card["data"]["sequences"] == 6 and card["data"]["seed"] == 5
    assert card["command"].startswith("train_dynamics --data")
    assert card["config"]["hidden"] == 8 and card["config"]["model"] == "bilstm"
    history = torch.load(out, weights_only=True)["history"]
    assert [h["epoch"] for h in history] == [1, 2, 3]
    assert history[-1]["train_loss"] < history[0]["train_loss"]

    again = train(dataset, out.parent)
    assert again.returncode == 0, again.stderr
    assert "resuming" in again.stdout and "after epoch 3 of 3" in again.stdout
    assert "epoch 1/3" not in again.stdout

    other = train(dataset, out.parent, "--rollout-steps", 2)
    assert other.returncode != 0
    assert "was made with config" in other.stderr and "Traceback" not in other.stderr


def test_eval_prints_one_json_line_and_writes_csv_and_plot(dataset, trained, tmp_path):
    mlp = tmp_path / "m" / "checkpoint.pt"
    made = train(dataset, mlp.parent, "--architecture", "mlp", "--json")
    assert made.returncode == 0, made.stderr
    assert json.loads(made.stdout)["epoch"] == 3  # --json: the final metrics, one line
    result = rosrun(
        "rope_learning_py",
        "eval_dynamics",
        "--model",
        f"net={trained[0]}",
        "--model",
        f"mlp={mlp}",
        "--data",
        dataset,
        "--horizon",
        5,
        "--json",
        "--out",
        tmp_path / "eval",
    )
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    figures = json.loads(lines[0])
    assert figures["sequences"] == 6 and set(figures["models"]) == {"net", "mlp", "identity"}
    for name in ("net", "mlp", "identity"):
        m = figures["models"][name]
        assert 0.0 <= m["rollout_avg_dev_1_m"] <= m["rollout_max_dev_1_m"]
        assert m["rollout_avg_dev_5_m"] > 0.0 and m["one_step_avg_dev_m"] > 0.0
    rows = (tmp_path / "eval" / "eval_dynamics.csv").read_text().splitlines()
    assert rows[0].startswith("model,step,avg_dev_mean_m") and len(rows) == 1 + 3 * 5
    assert (tmp_path / "eval" / "eval_dynamics.png").stat().st_size > 1000


def test_tools_refuse_bad_input_with_a_message(dataset, trained, tmp_path):
    result = rosrun(
        "rope_learning_py",
        "eval_dynamics",
        "--model",
        tmp_path / "none.pt",
        "--data",
        dataset,
        "--out",
        tmp_path / "e",
    )
    assert result.returncode == 1 and "does not exist" in result.stderr
    result = rosrun(
        "rope_learning_py",
        "eval_dynamics",
        "--model",
        trained[0],
        "--data",
        dataset,
        "--horizon",
        50,
        "--out",
        tmp_path / "e",
    )
    assert result.returncode == 1 and "horizon is 50, expected 1..5" in result.stderr
    result = rosrun(
        "rope_learning_py",
        "eval_dynamics",
        "--model",
        f"net={trained[0]}",
        "--model",
        f"net={trained[0]}",
        "--data",
        dataset,
        "--out",
        tmp_path / "e",
    )
    assert result.returncode == 2 and "--model: two are named 'net'" in result.stderr
    result = rosrun(
        "rope_learning_py",
        "train_dynamics",
        "--data",
        tmp_path / "none.h5",
        "--out",
        tmp_path / "x",
    )
    assert (
        result.returncode == 1 and "dataset" in result.stderr and "does not exist" in result.stderr
    )
    result = train(dataset, tmp_path / "y", "--fraction", 1.5)
    assert result.returncode == 1 and "fraction is 1.5" in result.stderr


def test_bench_reports_network_and_simulator_side_by_side(trained):
    result = rosrun(
        "rope_learning_py",
        "bench_dynamics",
        "--model",
        f"tiny={trained[0]}",
        "--sim-actions",
        5,
        "--repeats",
        1,
        "--json",
    )
    assert result.returncode == 0, result.stderr
    figures = json.loads(result.stdout.strip().splitlines()[-1])
    assert figures["simulator_ms_per_action"] > 0 and figures["simulator_ms_per_action_after"] > 0
    m = figures["models"]["tiny"]
    for batch in (1, 1000, 10000):
        assert m[f"ms_per_action_batch_{batch}"] > 0
    assert m["rollout_k990_t10_s"] > 0 and m["speedup_vs_simulator_batch_1000"] > 0
    new, main = m["rollout_k990_t10_new_thread_s"], m["rollout_k990_t10_via_main_thread_s"]
    assert new > 0 and main > 0 and math.isclose(m["new_thread_over_main_thread"], new / main)


def test_data_efficiency_prints_one_json_line_and_writes_its_files(dataset, tmp_path):
    args = ["--data", dataset, "--test", dataset, "--out", tmp_path / "eff", "--json"]
    small = ["--architectures", "mlp", "--fractions", 100, "--epochs", 1, "--steps-per-epoch", 2]
    result = rosrun("rope_learning_py", "dynamics_data_efficiency", *args, *small)
    assert result.returncode == 0, result.stderr
    (line,) = result.stdout.strip().splitlines()  # the progress went to stderr
    summary = json.loads(line)
    assert [(r["model"], r["fraction_pct"]) for r in summary["rows"]] == [("mlp", 100.0)]
    assert (
        summary["rows"][0]["one_step_avg_dev_m"] > 0 and summary["identity_one_step_avg_dev_m"] > 0
    )
    for name in ("data_efficiency.csv", "data_efficiency.png", "mlp_100.pt"):
        assert (tmp_path / "eff" / name).stat().st_size > 0
