"""The GPU path, checked and timed on a machine with an NVIDIA GPU: ``scripts/gpu_check``.

    scripts/gpu_check [--out FILE] [--epoch-images N] [--amp none|bf16] [--skip-timings]

It needs nothing but Python and a CUDA build of torch: no ROS, no catkin build, no data (the
images are made here) and no network. It runs the CUDA checks (the functions ``check_*`` below,
which pytest also runs as the tests marked ``cuda``), times one epoch of the ``paper`` and of the
``cpu`` perception presets on synthetic images, and times the bi-LSTM's 990 x 10 and
32 000 x 10 rollouts (the planner's batch, and the paper's), and writes every figure into one
JSON file. Without a GPU it says so and exits 0. Exit status 1 when a check fails.

The timed epoch is ``--epoch-images`` random images (content does not change a convolution's
speed) with their random chains, in batches of 32, through the coarse-to-fine training loss and
Adam, after a warm-up of 3 steps; the CPU figures for comparison come from ``bench_perception``
and ``bench_dynamics``."""

from __future__ import annotations

import argparse
import datetime
import json
import pathlib
import sys
import time
import traceback
from collections.abc import Callable

import torch

from rope_learning.dynamics.models import build_dynamics_model, dynamics_config
from rope_learning.dynamics.rollout import BatchedRollout, rollout
from rope_learning.perception.losses import levels_loss
from rope_learning.perception.model import PerceptionNet, normalize_images, perception_config
from rope_learning.training.devices import autocast

POINTS = 65


def random_chains(count: int, generator: torch.Generator, scale: float = 0.6) -> torch.Tensor:
    """Smooth random chains (count, 65, 2) in normalised image coordinates."""
    steps = torch.randn(count, POINTS, 2, generator=generator).cumsum(1)
    steps = steps - steps.mean(1, keepdim=True)
    return scale * steps / steps.abs().amax((1, 2), keepdim=True).clamp_min(1e-6)


def random_images(count: int, generator: torch.Generator) -> torch.Tensor:
    return torch.randint(0, 256, (count, 224, 224, 3), generator=generator, dtype=torch.uint8)


def straight_ropes(count: int, generator: torch.Generator) -> torch.Tensor:
    """Ropes of 65 points, 0.8 m long, at random angles and places (count, 65, 2), metres."""
    angle = torch.rand(count, generator=generator) * 6.283
    along = torch.linspace(-0.4, 0.4, POINTS)
    direction = torch.stack([angle.cos(), angle.sin()], -1)
    shift = (torch.rand(count, 1, 2, generator=generator) - 0.5) * 0.2
    return along[None, :, None] * direction[:, None, :] + shift


def random_actions(count: int, horizon: int, generator: torch.Generator):
    nodes = torch.randint(0, POINTS, (count, horizon), generator=generator)
    displacements = (torch.rand(count, horizon, 2, generator=generator) - 0.5) * 0.04
    return nodes, displacements


def _cuda() -> torch.device:
    if not torch.cuda.is_available():
        raise RuntimeError("torch sees no CUDA device")
    return torch.device("cuda")


def check_perception_forward_matches_cpu() -> str:
    """The coarse-to-fine network (cpu preset) gives the same chains on the GPU as on the CPU."""
    cuda, g = _cuda(), torch.Generator().manual_seed(0)
    torch.manual_seed(0)
    model = PerceptionNet(perception_config("coarse_to_fine", "cpu")).eval()
    images = normalize_images(random_images(8, g))
    with torch.no_grad():
        on_cpu = model(images)
        on_gpu = model.to(cuda)(images.to(cuda)).cpu()
    difference = float((on_cpu - on_gpu).abs().max())
    assert difference < 1e-3, f"GPU and CPU chains differ by {difference} (normalised units)"
    return f"largest difference {difference:.2e} normalised units"


def check_dynamics_rollout_matches_cpu() -> str:
    """A 10-step bi-LSTM rollout (cpu preset) on the GPU is the CPU's to 0.1 mm."""
    cuda, g = _cuda(), torch.Generator().manual_seed(1)
    torch.manual_seed(1)
    model = build_dynamics_model(dynamics_config("bilstm", "cpu")).eval()
    start = straight_ropes(1, g)[0]
    nodes, displacements = random_actions(64, 10, g)
    with torch.no_grad():
        on_cpu = rollout(model, start, nodes, displacements)
        on_gpu = rollout(model.to(cuda), start.to(cuda), nodes.to(cuda), displacements.to(cuda))
    difference = float((on_cpu - on_gpu.cpu()).abs().max())
    assert difference < 1e-4, f"GPU and CPU rollouts differ by {difference} m"
    return f"largest difference {difference * 1000:.4f} mm"


def check_batched_rollout_splits_large_requests() -> str:
    """dynamics_server's engine gives the same costs for 5 000 sequences in batches of 1 024 as
    in one batch on the GPU."""
    cuda, g = _cuda(), torch.Generator().manual_seed(2)
    model = build_dynamics_model(dynamics_config("bilstm", "cpu"))
    start, goal = straight_ropes(2, g)
    nodes, displacements = random_actions(5000, 10, g)
    whole, _ = BatchedRollout(model, str(cuda), max_batch=16384)(start, nodes, displacements, goal)
    split, _ = BatchedRollout(model, str(cuda), max_batch=1024)(start, nodes, displacements, goal)
    difference = float(abs(whole - split).max())
    assert difference < 1e-6, f"costs differ by {difference} between batch sizes"
    return f"largest cost difference {difference:.2e}"


def check_bf16_training_lowers_the_loss() -> str:
    """Twenty Adam steps in bf16 autocast on one batch lower the coarse-to-fine loss, finite."""
    cuda, g = _cuda(), torch.Generator().manual_seed(3)
    torch.manual_seed(3)
    model = PerceptionNet(perception_config("coarse_to_fine", "cpu")).to(cuda).train()
    images = normalize_images(random_images(16, g)).to(cuda)
    chains = random_chains(16, g).to(cuda)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-3)
    losses = []
    for _ in range(20):
        with autocast(cuda, "bf16"):
            levels = model.levels(images)
        loss = levels_loss([level.float() for level in levels], chains)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        losses.append(float(loss.detach()))
    assert all(torch.isfinite(torch.tensor(losses))), f"losses {losses}"
    assert losses[-1] < 0.8 * losses[0], f"loss went from {losses[0]} to {losses[-1]}"
    return f"loss {losses[0]:.4f} -> {losses[-1]:.4f}"


CHECKS: list[Callable[[], str]] = [
    check_perception_forward_matches_cpu,
    check_dynamics_rollout_matches_cpu,
    check_batched_rollout_splits_large_requests,
    check_bf16_training_lowers_the_loss,
]


def time_perception_epoch(preset: str, images: int, amp: str, batch: int = 32) -> dict:
    """Seconds for one training epoch of ``images`` synthetic images (coarse-to-fine ``preset``,
    its levels' loss, Adam), channels-last, after 3 warm-up steps."""
    cuda, g = _cuda(), torch.Generator().manual_seed(4)
    torch.manual_seed(4)
    model = PerceptionNet(perception_config("coarse_to_fine", preset)).to(cuda).train()
    model = model.to(memory_format=torch.channels_last)
    optimizer = torch.optim.Adam(model.parameters(), lr=1e-4)
    data = random_images(min(images, 512), g).pin_memory()
    chains = random_chains(len(data), g).pin_memory()

    def step(first: int) -> None:
        rows = torch.arange(first, first + batch) % len(data)
        x = normalize_images(data[rows].to(cuda, non_blocking=True))
        x = x.contiguous(memory_format=torch.channels_last)
        with autocast(cuda, amp):
            levels = model.levels(x)
        loss = levels_loss([level.float() for level in levels], chains[rows].to(cuda))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    for first in range(0, 3 * batch, batch):
        step(first)
    torch.cuda.synchronize()
    began = time.perf_counter()
    steps = max(1, images // batch)
    for k in range(steps):
        step(k * batch)
    torch.cuda.synchronize()
    seconds = time.perf_counter() - began
    return {
        "preset": preset,
        "images": steps * batch,
        "batch_size": batch,
        "amp": amp,
        "epoch_s": round(seconds, 3),
        "images_per_s": round(steps * batch / seconds, 1),
        "parameters": sum(p.numel() for p in model.parameters()),
    }


def time_rollout(sequences: int, horizon: int, preset: str, repeats: int = 5) -> dict:
    """The median seconds of a bi-LSTM (``preset``) rollout of ``sequences`` x ``horizon``
    actions from one start with a goal's costs, as dynamics_server answers one (in one batch)."""
    cuda, g = _cuda(), torch.Generator().manual_seed(5)
    model = build_dynamics_model(dynamics_config("bilstm", preset))
    engine = BatchedRollout(model, str(cuda), max_batch=max(sequences, 1))
    start, goal = straight_ropes(2, g)
    nodes, displacements = random_actions(sequences, horizon, g)
    engine(start, nodes, displacements, goal)  # warm-up
    times = []
    for _ in range(repeats):
        torch.cuda.synchronize()
        began = time.perf_counter()
        engine(start, nodes, displacements, goal)
        torch.cuda.synchronize()
        times.append(time.perf_counter() - began)
    return {
        "preset": preset,
        "sequences": sequences,
        "horizon": horizon,
        "median_s": round(sorted(times)[len(times) // 2], 4),
        "repeats": repeats,
    }


def run_checks(log: Callable[[str], None]) -> list[dict]:
    results = []
    for check in CHECKS:
        began = time.perf_counter()
        try:
            detail, passed = check(), True
        except Exception as error:  # a failed check is reported, the others still run
            detail, passed = f"{type(error).__name__}: {error}", False
            traceback.print_exc()
        results.append(
            {
                "check": check.__name__,
                "passed": passed,
                "detail": detail,
                "seconds": round(time.perf_counter() - began, 2),
            }
        )
        log(f"gpu_check: {'PASS' if passed else 'FAIL'} {check.__name__}: {detail}")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default="runs/gpu_check.json", help="the JSON report")
    parser.add_argument("--epoch-images", type=int, default=4096, help="images per timed epoch")
    parser.add_argument("--amp", choices=["none", "bf16"], default="bf16")
    parser.add_argument("--skip-timings", action="store_true", help="the checks only")
    args = parser.parse_args(argv)
    if args.epoch_images < 32:
        parser.error(f"--epoch-images is {args.epoch_images}, expected at least 32 (one batch)")
    if not torch.cuda.is_available():
        build = f"torch {torch.__version__}, CUDA build {torch.version.cuda or 'none'}"
        print(f"gpu_check: no GPU is present ({build}); nothing to check, exit 0")
        return 0

    def log(text: str) -> None:
        print(text, flush=True)

    report: dict = {
        "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M"),
        "torch": torch.__version__,
        "cuda": torch.version.cuda,
        "device": torch.cuda.get_device_name(0),
        "checks": run_checks(log),
    }
    if not args.skip_timings:
        report["perception_epochs"] = []
        for preset in ("cpu", "paper"):
            figures = time_perception_epoch(preset, args.epoch_images, args.amp)
            log(f"gpu_check: perception {preset} preset: {figures}")
            report["perception_epochs"].append(figures)
        report["rollouts"] = []
        for sequences in (990, 32000):
            for preset in ("cpu", "paper"):
                figures = time_rollout(sequences, 10, preset)
                log(f"gpu_check: rollout {sequences} x 10, {preset} preset: {figures}")
                report["rollouts"].append(figures)
    out = pathlib.Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(report, indent=2) + "\n")
    failed = [c["check"] for c in report["checks"] if not c["passed"]]
    log(f"gpu_check: wrote {out}; {len(CHECKS) - len(failed)} of {len(CHECKS)} checks passed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
