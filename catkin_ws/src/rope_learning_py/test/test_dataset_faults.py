"""Faulty dataset files, made from real generate_dataset output, are refused by the loaders and
the tools (exit 1) with a message naming the file and the field: a missing or truncated shard, a
shard of another seed, domain or kind, NaN states and action nodes outside 0..64."""

import pathlib
import shutil

import h5py
import numpy as np
import pytest

from rope_common.dataset_files import DatasetFileError
from rope_common.testing import rosrun
from rope_learning.dynamics.data import load_sequences
from rope_learning.finetuning.data import load_sequences as load_unlabelled
from rope_learning.perception.data import load_perception

MODELS = pathlib.Path(__file__).resolve().parents[4] / "models"


@pytest.fixture(scope="module")
def made(tmp_path_factory, make_dataset):
    def generate(out, *extra, kind="dynamics", seed=5):
        steps = 3 if kind == "dynamics" else None
        return make_dataset(out, kind, 4, seed, "--shard-size", 2, *extra, steps=steps)

    root = tmp_path_factory.mktemp("faults")
    return {
        "dynamics": generate(root / "dynamics" / "set.h5", "--no-images"),
        "seed6": generate(root / "seed6" / "set.h5", "--no-images", seed=6),
        "real": generate(root / "real" / "set.h5", "--no-images", "--domain", "real"),
        "perception": generate(root / "perception" / "set.h5", kind="perception"),
        "images": generate(root / "images" / "set.h5"),
    }


def copy_of(index, tmp_path):
    """The index and its shards in a fresh folder; returns the new index's path."""
    folder = tmp_path / index.parent.name
    shutil.copytree(index.parent, folder)
    return folder / index.name


def shard(index, number):
    return index.with_name(f"{index.stem}_{number:05d}.h5")


def test_the_made_files_load(made):
    sequences, _ = load_sequences(made["dynamics"])
    assert sequences.num_sequences == 4 and sequences.steps == 3
    assert sequences.states.abs().amax(dim=(1, 2, 3)).min() > 0.01  # no rope read as zeros
    assert len(load_perception(made["perception"])) == 4
    assert len(load_unlabelled(made["images"])) == 16


def test_a_missing_shard_is_named_not_read_as_zeros(made, tmp_path):
    index = copy_of(made["dynamics"], tmp_path)
    shard(index, 1).unlink()
    with h5py.File(index) as f:  # what HDF5 alone would have given
        assert np.all(f["states"][2:] == 0.0)
    with pytest.raises(DatasetFileError, match=r"shard .*set_00001\.h5 does not exist"):
        load_sequences(index)
    result = rosrun("rope_learning_py", "train_dynamics", "--data", index, "--out", tmp_path / "r")
    assert result.returncode == 1
    assert "set_00001.h5 does not exist" in result.stderr and str(index) in result.stderr


def test_a_truncated_shard_is_named(made, tmp_path):
    index = copy_of(made["dynamics"], tmp_path)
    data = shard(index, 0).read_bytes()
    shard(index, 0).write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetFileError, match=r"shard .*set_00000\.h5 cannot be read"):
        load_sequences(index)


@pytest.mark.parametrize(
    ("other", "field"),
    [("seed6", "seed 6, the index 5"), ("real", "domain 'real', the index 'plain'")],
)
def test_a_shard_of_another_dataset_is_named_with_the_field(made, tmp_path, other, field):
    index = copy_of(made["dynamics"], tmp_path)
    shutil.copy(shard(made[other], 1), shard(index, 1))
    with pytest.raises(DatasetFileError, match=r"shard .*set_00001\.h5 has " + field):
        load_sequences(index)


def test_a_file_of_the_other_kind_is_refused_by_each_loader(made, tmp_path):
    with pytest.raises(DatasetFileError, match="kind is 'perception', expected 'dynamics'"):
        load_sequences(made["perception"])
    with pytest.raises(DatasetFileError, match="kind is 'dynamics', expected 'perception'"):
        load_perception(made["images"])
    with pytest.raises(DatasetFileError, match="kind is 'perception', expected 'dynamics'"):
        load_unlabelled(made["perception"])
    result = rosrun(
        "rope_learning_py",
        "eval_dynamics",
        "--model",
        MODELS / "dynamics_cpu.pt",
        "--data",
        made["perception"],
        "--out",
        tmp_path / "e",
    )
    assert result.returncode == 1 and "kind is 'perception'" in result.stderr


def single_file(index, tmp_path):
    """The dataset's first shard alone, as a one-file dataset that can be edited."""
    path = tmp_path / "one.h5"
    shutil.copy(shard(index, 0), path)
    return path


def test_nan_states_are_named_with_the_item(made, tmp_path):
    path = single_file(made["dynamics"], tmp_path)
    with h5py.File(path, "r+") as f:
        f["states"][1, 2, 7] = [np.nan, 0.0]
    with pytest.raises(DatasetFileError, match=r"'states' of item 1 holds NaN"):
        load_sequences(path)
    path = single_file(made["perception"], tmp_path)
    with h5py.File(path, "r+") as f:
        f["states"][0, 3] = [np.inf, 0.0]
    with pytest.raises(DatasetFileError, match=r"'states' of item 0 holds NaN or Inf"):
        load_perception(path)


def test_action_nodes_outside_the_rope_are_named(made, tmp_path):
    path = single_file(made["dynamics"], tmp_path)
    with h5py.File(path, "r+") as f:
        f["action_node"][1, 2] = 70
    with pytest.raises(DatasetFileError, match=r"'action_node' of item 1 step 2 is 70, expected"):
        load_sequences(path)
    result = rosrun("rope_learning_py", "train_dynamics", "--data", path, "--out", tmp_path / "r")
    assert result.returncode == 1 and "'action_node' of item 1 step 2 is 70" in result.stderr
