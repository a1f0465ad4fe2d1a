"""The CUDA checks of scripts/gpu_check as tests: skipped, not failed, where torch sees no GPU
(conftest.py skips every test marked ``cuda`` there); and gpu_check itself where there is none."""

import pathlib
import subprocess

import pytest
import torch

from rope_learning import gpu_check

pytestmark = pytest.mark.unit

SCRIPT = pathlib.Path(__file__).resolve().parents[4] / "scripts" / "gpu_check"


@pytest.mark.cuda
@pytest.mark.parametrize("check", gpu_check.CHECKS, ids=lambda check: check.__name__)
def test_cuda_check(check):
    assert check()


@pytest.mark.skipif(torch.cuda.is_available(), reason="there is a GPU: gpu_check checks it")
def test_gpu_check_without_a_gpu_says_so_and_exits_0(tmp_path):
    done = subprocess.run(
        [str(SCRIPT), "--out", str(tmp_path / "report.json")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "no GPU is present" in done.stdout
    assert not (tmp_path / "report.json").exists()
