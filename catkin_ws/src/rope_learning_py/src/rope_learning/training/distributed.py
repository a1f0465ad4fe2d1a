"""Data-parallel training under torchrun, for every training tool of this package.

    torchrun --standalone --nproc-per-node 2 train_dynamics --data D --out RUN ...

A run's global batch does not depend on how many processes share it. Every process draws the same
seeded order and the same augmentation for the whole global batch, then trains on its own rows of
it (rows ``rank::world_size``, the interleaving of torch's DistributedSampler), and
DistributedDataParallel averages the gradients. Each process's loss is weighted by its share of
the batch (:meth:`World.share`), and batch norms normalise with the statistics of the whole batch
(:func:`sync_batch_norms`), so N processes compute the gradient that one process computes for the
same batch: their weights agree with a single process's to rounding. Rank 0 alone validates, logs,
shows progress and writes checkpoints, curves and cards; every rank resumes from the same
checkpoint, which holds nothing about the world size, so a run may resume on any number of
processes.

Without torchrun's environment (``WORLD_SIZE`` unset or 1) nothing here does anything: the single
process runs exactly as before. Backend ``gloo`` on the CPU, ``nccl`` on CUDA (one GPU per process,
``cuda:LOCAL_RANK``).
"""

from __future__ import annotations

import contextlib
import datetime
import os
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import torch
import torch.distributed as dist
from torch import nn


@dataclass(frozen=True)
class World:
    """This process's place among the ``size`` processes of a data-parallel run."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def active(self) -> bool:
        return self.size > 1

    @property
    def main(self) -> bool:
        """Whether this process validates, logs and writes the run's files (rank 0)."""
        return self.rank == 0

    def rows(self, count: int) -> torch.Tensor:
        """This process's rows of a global batch of ``count`` rows (``rank::size``)."""
        return torch.arange(self.rank, count, self.size)

    def part(self, batch: Any) -> Any:
        """This process's rows of a global batch (a tensor or a list)."""
        return batch[self.rank :: self.size] if self.active else batch

    def share(self, local_count: int, global_count: int) -> float:
        """The weight of this process's mean loss so that DDP's average over the processes is the
        mean over the whole batch: ``local_count * size / global_count``."""
        return local_count * self.size / global_count

    def sum(self, values: Sequence[float]) -> list[float]:
        """``values`` summed over the processes (float64), the same list on every one."""
        if not self.active:
            return list(values)
        tensor = torch.tensor(list(values), dtype=torch.float64, device=_collective_device())
        dist.all_reduce(tensor)
        return tensor.cpu().tolist()

    def tensor_sum(self, tensor: torch.Tensor) -> torch.Tensor:
        """``tensor`` (detached) summed over the processes: a batch-wide normaliser of a loss."""
        total = tensor.detach().clone()
        if self.active:
            dist.all_reduce(total)
        return total

    def broadcast(self, value: Any) -> Any:
        """Rank 0's ``value`` (any picklable object), on every process."""
        if not self.active:
            return value
        box = [value]
        dist.broadcast_object_list(box, src=0)
        return box[0]

    def barrier(self) -> None:
        if self.active:
            dist.barrier()

    def wrap(self, module: nn.Module, unused_parameters: bool = False) -> nn.Module:
        """``module`` in DistributedDataParallel (its batch norms synchronised) when the run has
        several processes, else ``module`` itself. ``unused_parameters``: some parameters get no
        gradient in a step (a head the loss leaves out), which DDP must then look for."""
        if not self.active:
            return module
        sync_batch_norms(module)
        # Harmless here: a parameter made as a slice (its gradient's strides), and the
        # differentiable all_reduce that the synchronised batch norm needs (the functional
        # collectives that replace it have no gradient).
        warnings.filterwarnings("ignore", message="Grad strides do not match bucket view")
        warnings.filterwarnings("ignore", message=".*nn.functional.all_reduce is deprecated")
        device = next(module.parameters()).device
        return nn.parallel.DistributedDataParallel(
            module,
            device_ids=[device.index] if device.type == "cuda" else None,
            find_unused_parameters=unused_parameters,
        )

    def log(self, log: Callable[[str], None]) -> Callable[[str], None]:
        """``log`` on rank 0, a function that prints nothing on the other ranks."""
        return log if self.main else _silent


def _silent(_text: str) -> None:
    """The log of a rank other than 0: nothing."""


_WORLD = World()


def current() -> World:
    """The world :func:`setup` joined (a single process before it, or without torchrun)."""
    return _WORLD


def _collective_device() -> str:
    return "cuda" if dist.get_backend() == "nccl" else "cpu"


def setup(device: str) -> tuple[World, str]:
    """Joins the process group torchrun describes in the environment (``RANK``,
    ``WORLD_SIZE``, ``LOCAL_RANK``, ``MASTER_ADDR``, ``MASTER_PORT``) and returns the world and
    this process's device: ``device`` itself, or ``cuda:LOCAL_RANK`` for ``cuda``. Without
    torchrun (or with one process) the single-process world and ``device``."""
    global _WORLD
    size = int(os.environ.get("WORLD_SIZE", "1"))
    if size <= 1:
        return _WORLD, device
    for name in ("RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        if name not in os.environ:
            raise ValueError(
                f"WORLD_SIZE is {size} but {name} is not set: launch with torchrun, which sets "
                "RANK, LOCAL_RANK, MASTER_ADDR and MASTER_PORT"
            )
    rank, local_rank = int(os.environ["RANK"]), int(os.environ["LOCAL_RANK"])
    if device.startswith("cuda"):
        if ":" in device:
            raise ValueError(
                f"device is {device!r}; under torchrun give plain cuda: each process takes "
                "cuda:LOCAL_RANK"
            )
        torch.cuda.set_device(local_rank)
        device, backend = f"cuda:{local_rank}", "nccl"
    else:
        backend = "gloo"
    if not dist.is_initialized():
        dist.init_process_group(
            backend, rank=rank, world_size=size, timeout=datetime.timedelta(minutes=60)
        )
    _WORLD = World(rank=rank, size=size, local_rank=local_rank)
    return _WORLD, device


def teardown() -> None:
    """Leaves the process group (at the end of a tool)."""
    global _WORLD
    if dist.is_initialized():
        dist.destroy_process_group()
    _WORLD = World()


class LossModule(nn.Module):
    """``loss(model, *args)`` as the forward of a module, so that DistributedDataParallel sees
    every use of the model in a step (a rollout calls it several times, the perception loss calls
    its parts) as one forward before one backward."""

    def __init__(self, model: nn.Module, loss: Callable[..., torch.Tensor]) -> None:
        super().__init__()
        self.model = model
        self.loss = loss

    def forward(self, *args: Any, **kwargs: Any) -> torch.Tensor:
        return self.loss(self.model, *args, **kwargs)


def _synced_forward(self: nn.modules.batchnorm._BatchNorm, x: torch.Tensor) -> torch.Tensor:
    """Batch norm over the whole global batch: the mean and then the variance summed over the
    processes (differentiably: the backward sums the statistics' gradients back), the running
    statistics updated as torch's own batch norm updates them."""
    if not (_SYNC_ON[0] and self.training and dist.is_initialized() and dist.get_world_size() > 1):
        return type(self).__mro__[1].forward(self, x)
    from torch.distributed.nn.functional import all_reduce  # noqa: PLC0415 (distributed only)

    self._check_input_dim(x)
    dims = [0, *range(2, x.dim())]
    shape = [1, -1] + [1] * (x.dim() - 2)
    # Sums in float64, as torch's own CPU batch norm accumulates: in float32 a channel of small
    # variance loses digits that the normalisation then magnifies.
    wide = x.double()
    count = wide.new_tensor([x.numel() / x.shape[1]])
    totals = all_reduce(torch.cat([wide.sum(dims), count]))
    n = totals[-1]
    mean = totals[:-1] / n
    centred = wide - mean.view(shape)
    var = all_reduce(centred.pow(2).sum(dims)) / n
    if self.track_running_stats and self.running_mean is not None:
        with torch.no_grad():
            self.num_batches_tracked += 1
            factor = (
                1.0 / float(self.num_batches_tracked) if self.momentum is None else self.momentum
            )
            unbiased = var * n / (n - 1).clamp(min=1)
            self.running_mean.mul_(1 - factor).add_(factor * mean.to(x.dtype))
            self.running_var.mul_(1 - factor).add_(factor * unbiased.to(x.dtype))
    out = (centred * torch.rsqrt(var + self.eps).view(shape)).to(x.dtype)
    if self.affine:
        out = out * self.weight.view(shape) + self.bias.view(shape)
    return out


_SYNCED: dict[type, type] = {}
_SYNC_ON = [True]


@contextlib.contextmanager
def local_statistics() -> Iterator[None]:
    """Batch norms normalise over this process's batch alone inside the block: for a pass every
    process makes over the same images (the batch-norm recalibration after an epoch)."""
    _SYNC_ON[0] = False
    try:
        yield
    finally:
        _SYNC_ON[0] = True


def sync_batch_norms(model: nn.Module) -> nn.Module:
    """Makes every batch norm of ``model`` normalise over the whole global batch while training
    under several processes (on the CPU's gloo as on nccl; torch's SyncBatchNorm needs a GPU).
    The weights and buffers are untouched, so checkpoints are unchanged."""
    for module in model.modules():
        cls = type(module)
        if isinstance(module, nn.modules.batchnorm._BatchNorm) and cls not in _SYNCED.values():
            if cls not in _SYNCED:
                _SYNCED[cls] = type("Synced" + cls.__name__, (cls,), {"forward": _synced_forward})
            module.__class__ = _SYNCED[cls]
    return model
