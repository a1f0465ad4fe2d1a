"""Where a training step runs: batches moved to the device (through pinned memory on CUDA, so the
copy overlaps the step before it) and mixed precision (``amp``: "none" or "bf16")."""

from __future__ import annotations

import contextlib

import torch

AMP_MODES = ("none", "bf16")


def check_amp(amp: str, device: str | torch.device) -> None:
    """A clear error for an ``amp`` this package does not know."""
    if amp not in AMP_MODES:
        raise ValueError(f"training option amp is {amp!r}, expected one of {list(AMP_MODES)}")
    del device  # bf16 autocast exists on the CPU and on CUDA alike


def autocast(device: str | torch.device, amp: str) -> contextlib.AbstractContextManager:
    """``torch.autocast`` in bfloat16 for ``amp == "bf16"``, else nothing."""
    if amp == "none":
        return contextlib.nullcontext()
    return torch.autocast(device_type=torch.device(device).type, dtype=torch.bfloat16)


def to_device(device: str | torch.device, *tensors: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """``tensors`` on ``device``; from pinned memory and without blocking on CUDA."""
    device = torch.device(device)
    if device.type != "cuda":
        return tuple(t.to(device) for t in tensors)
    return tuple(t.pin_memory().to(device, non_blocking=True) for t in tensors)
