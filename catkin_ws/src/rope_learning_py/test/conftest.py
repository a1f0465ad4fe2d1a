"""Fixtures of the perception tool tests (test_perception_tools.py, test_perception_cli.py): a
tiny dataset made by the real simulator and a tiny network trained on it once per session. The
unit tier (conftest.py at the root) imports this file too: the build is imported in the fixtures."""

import pytest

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


@pytest.fixture(scope="session")
def perception_data(tmp_path_factory):
    from rope_common.testing import rosrun  # noqa: PLC0415 (the catkin build)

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


@pytest.fixture(scope="session")
def perception_run(perception_data, tmp_path_factory):
    folder = tmp_path_factory.mktemp("perception_run")
    config = folder / "tiny.yaml"
    config.write_text(TINY_CONFIG)
    out = folder / "tiny" / "checkpoint.pt"  # in the run folder, with checkpoint.png, card.json
    result = train_perception(config, perception_data, out.parent)
    assert result.returncode == 0, result.stderr
    return out, config, result


def train_perception(config, data, run, *extra):
    """rosrun train_perception --config CONFIG --data DATA --out RUN --quiet EXTRA..."""
    from rope_common.testing import rosrun  # noqa: PLC0415 (the catkin build)

    return rosrun(
        "rope_learning_py",
        "train_perception",
        "--config",
        config,
        "--data",
        data,
        "--out",
        run,
        "--quiet",
        *extra,
    )


@pytest.fixture(scope="session")
def train_tool():
    """train_perception on the command line, as a function (see ``train_perception``)."""
    return train_perception


@pytest.fixture(scope="session")
def tiny_config() -> str:
    """The YAML of the tiny network (model and training sections)."""
    return TINY_CONFIG


def generate_dataset(out, kind, count, seed, *args, steps=None):
    """A small dataset made by the real simulator (``rosrun panda_bullet_sim generate_dataset``)
    at ``out``, its folder created; further generator flags in ``args``. Returns ``out``."""
    from rope_common.testing import rosrun  # noqa: PLC0415 (the catkin build)

    out.parent.mkdir(parents=True, exist_ok=True)
    made = rosrun(
        "panda_bullet_sim",
        "generate_dataset",
        "--kind",
        kind,
        "--count",
        count,
        *(("--steps", steps) if steps is not None else ()),
        "--seed",
        seed,
        "--out",
        out,
        *args,
    )
    assert made.returncode == 0, made.stderr
    return out


@pytest.fixture(scope="session")
def make_dataset():
    """generate_dataset above, as a function for the tests' own fixtures."""
    return generate_dataset
