"""resume_run: which checkpoints a training run continues from and which it refuses."""

import dataclasses
import pathlib

import pytest
import torch

from rope_learning.training.checkpoints import CheckpointError, save_checkpoint
from rope_learning.training.run import resume_run

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


@dataclasses.dataclass
class Options:
    epochs: int = 4
    learning_rate: float = 1e-3
    threads: int = 0
    new_option: float = 0.0  # one a checkpoint written before it was added does not have


def write_run(path: pathlib.Path, options: dict, epoch: int = 2) -> None:
    model = torch.nn.Linear(2, 2)
    optimizer = torch.optim.Adam(model.parameters())
    save_checkpoint(
        path,
        "test",
        {"width": 2},
        model,
        {"epoch": epoch},
        extra={
            "options": options,
            "optimizer": optimizer.state_dict(),
            "history": [{"epoch": e + 1} for e in range(epoch)],
            "epoch": epoch,
        },
    )


def resume(path: pathlib.Path, options: Options, **kwargs):
    model = torch.nn.Linear(2, 2)
    optimizer = torch.optim.Adam(model.parameters())
    return resume_run(
        path,
        "test",
        {"width": 2},
        options,
        model,
        optimizer,
        options.epochs,
        lambda _: None,
        **kwargs,
    )


def test_resumes_its_own_run_and_ignores_the_thread_count(tmp_path):
    path = tmp_path / "run.pt"
    write_run(path, dataclasses.asdict(Options(threads=2)))
    history, epoch = resume(path, Options(threads=1))
    assert epoch == 2 and len(history) == 2
    assert resume(path, Options(), resume=False) == ([], 0)
    assert resume(tmp_path / "none.pt", Options()) == ([], 0)


def test_an_option_the_checkpoint_predates_counts_as_its_default(tmp_path):
    path = tmp_path / "old.pt"
    old = dataclasses.asdict(Options())
    del old["new_option"]
    write_run(path, old)
    assert resume(path, Options())[1] == 2
    with pytest.raises(CheckpointError, match="remove the file or pass another --out"):
        resume(path, Options(new_option=0.5))


def test_other_options_are_refused_unless_ignored(tmp_path):
    path = tmp_path / "run.pt"
    write_run(path, dataclasses.asdict(Options()))
    with pytest.raises(CheckpointError, match="learning_rate"):
        resume(path, Options(learning_rate=1e-2))
    with pytest.raises(CheckpointError):
        resume(path, Options(epochs=8))
    assert resume(path, Options(epochs=8), ignore=frozenset({"epochs"}))[1] == 2
