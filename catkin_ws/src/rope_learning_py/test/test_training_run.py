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


@dataclasses.dataclass
class FitOptions:
    epochs: int = 3
    seed: int = 5


def test_fit_run_trains_every_epoch_once_and_resumes_after_the_last(tmp_path):
    from rope_learning.training.fit import FitRun, epoch_generator  # noqa: PLC0415

    out = tmp_path / "run.pt"
    seen, plotted = [], []

    def run(epochs: int) -> list[dict]:
        model = torch.nn.Linear(2, 2)
        optimizer = torch.optim.SGD(model.parameters(), lr=0.1)
        fit = FitRun(out, "test", {"width": 2}, FitOptions(epochs=epochs), model, optimizer, str)

        def train_epoch(epoch: int, generator: torch.Generator) -> dict:
            seen.append((epoch, torch.rand(1, generator=generator).item()))
            return {"epoch_s": 0.0, "loss": float(epoch)}

        return fit.fit(
            train_epoch,
            lambda metrics: f"epoch {metrics['epoch']}",
            lambda history, path: plotted.append((len(history), path.suffix)),
            lambda: {"data": {"n": 1}},
        )

    first = run(2)
    assert [h["epoch"] for h in first] == [1, 2] and plotted == [(1, ".png"), (2, ".png")]
    payload = torch.load(out, weights_only=True)
    assert payload["epoch"] == 2 and payload["data"] == {"n": 1} and "optimizer" in payload
    # the same run for 3 epochs would be refused (another options); 2 again trains nothing
    with pytest.raises(CheckpointError, match="was made with config"):
        run(3)
    assert [h["epoch"] for h in run(2)] == [1, 2]
    assert [epoch for epoch, _ in seen] == [0, 1]
    # each epoch's generator is the run's seed and the epoch: the same after a resume
    assert seen[1][1] == torch.rand(1, generator=epoch_generator(5, 1)).item()


def test_load_init_weights_takes_the_same_network_and_refuses_another(tmp_path):
    from rope_learning.training.checkpoints import load_init_weights  # noqa: PLC0415

    source = torch.nn.Linear(2, 2)
    save_checkpoint(tmp_path / "a.pt", "test", {"width": 2}, source, {})
    target = torch.nn.Linear(2, 2)
    load_init_weights(tmp_path / "a.pt", "test", target, {"width": 2})
    assert torch.equal(target.weight, source.weight)
    with pytest.raises(CheckpointError, match="has config \\{'width': 2\\}, this run has"):
        load_init_weights(tmp_path / "a.pt", "test", target, {"width": 3})
    # compared after the normalisation a tool gives (its defaults filled in, say)
    load_init_weights(tmp_path / "a.pt", "test", target, {"width": 3}, lambda config: {})
