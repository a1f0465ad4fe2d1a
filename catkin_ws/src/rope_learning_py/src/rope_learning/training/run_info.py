"""What a tool records about the run that made a file: the command, the commit, the time."""

from __future__ import annotations

import datetime
import pathlib
import shlex
import subprocess
import sys

import torch


def pick_device(name: str) -> str:
    """``auto`` is ``cuda`` when a GPU is there, else ``cpu``; other names are checked."""
    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device is {name!r}, but torch sees no CUDA device")
    if name != "cpu" and not name.startswith("cuda"):
        raise ValueError(f"device is {name!r}, expected auto, cpu or cuda[:N]")
    return name


def git_commit(where: pathlib.Path | None = None) -> str:
    where = where or pathlib.Path(__file__).resolve().parent
    try:
        out = subprocess.run(
            ["git", "-C", str(where), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(where), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        return out + ("+uncommitted changes" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_record() -> dict[str, str]:
    return {
        "command": " ".join(
            shlex.quote(a) for a in [pathlib.Path(sys.argv[0]).name, *sys.argv[1:]]
        ),
        "commit": git_commit(),
        "date_utc": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M"),
        "torch": torch.__version__,
    }
