"""finetune_ablation: variants run as independent jobs side by side (as a batch system would run
them), then one evaluation that reads every finished variant under its label; bad input exits 2
naming the flag."""

import json
import subprocess

import pytest

from rope_common.node_params import shipped_model
from rope_common.testing import rosrun

MODEL = shipped_model("perception_c2f_cpu.pt")


def ablation(runs, config, data, *args):
    return [
        "rosrun",
        "rope_bringup",
        "finetune_ablation",
        "--pretrained",
        str(MODEL),
        "--runs",
        str(runs),
        "--config",
        str(config),
        "--sequences",
        str(data),
        "--validation",
        str(data),
        "--test",
        str(data),
        "--limit-sequences",
        "2",
        *map(str, args),
    ]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    out = tmp_path_factory.mktemp("ablation") / "real.h5"
    made = rosrun(
        "panda_bullet_sim",
        "generate_dataset",
        "--kind",
        "dynamics",
        "--domain",
        "real",
        "--count",
        2,
        "--steps",
        2,
        "--seed",
        11,
        "--out",
        out,
    )
    assert made.returncode == 0, made.stderr
    return out


def test_variants_as_independent_jobs_then_one_evaluation(data, tmp_path):
    config = tmp_path / "finetune.yaml"
    config.write_text("finetune:\n  epochs: 1\n  pairs_per_batch: 2\n  quantile: 0.5\n")
    runs = tmp_path / "runs"
    jobs = [
        subprocess.Popen(
            ablation(runs, config, data, "--variant", "curriculum"),
            text=True,
            stderr=subprocess.PIPE,
        ),
        subprocess.Popen(
            ablation(
                runs, config, data, "--variant", "wide", "--label", "sigma4", "--", "--sigma-px", 4
            ),
            text=True,
            stderr=subprocess.PIPE,
        ),
    ]
    for job in jobs:
        _, err = job.communicate(timeout=600)
        assert job.returncode == 0, err
    assert (runs / "wide" / "variant.args").read_text().split() == ["--sigma-px", "4"]
    done = subprocess.run(ablation(runs, config, data, "--eval"), capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    report = json.loads((runs / "eval.json").read_text())
    assert [m["model"] for m in report["models"]] == ["pretrained", "curriculum", "sigma4"]


def test_bad_input_is_refused_with_the_flag_named(data, tmp_path):
    config = tmp_path / "none.yaml"
    for args, message in [
        (["--variant", "nonsense"], "--variant nonsense is not a standard variant"),
        (["--all", "--jobs", "0"], "--jobs is '0'"),
        (["--eval"], "no finished variant"),
        (["--frobnicate"], "unknown argument '--frobnicate'"),
    ]:
        done = subprocess.run(
            ablation(tmp_path / "r", config, data, *args), capture_output=True, text=True
        )
        assert done.returncode == 2 and message in done.stderr, (args, done.stderr)
