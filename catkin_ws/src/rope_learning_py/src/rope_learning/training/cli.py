"""The command-line contract of every rope_learning tool, written once:

- models as ``--model [NAME=]FILE`` (a bare FILE is named by its stem);
- ``--out DIR``: everything a tool writes goes into DIR;
- ``--json``: one JSON line on stdout summarising the run, and nothing else there;
- exit status 2 for a usage error (argparse's), 1 for a runtime error, with a message naming the
  field and the value.

The training tools also share the YAML config (``--config``, one section per tool, overridden by
the option flags), resuming (``--no-resume``), progress (``--quiet``) and the card they write
beside the checkpoint."""

from __future__ import annotations

import argparse
import json
import pathlib
import sys
from collections.abc import Callable
from typing import Any

import torch
import yaml

from rope_learning.training import distributed
from rope_learning.training.checkpoints import CheckpointError
from rope_learning.training.run_info import pick_device, run_record

#: What a training or evaluation tool reports as a runtime error (exit status 1).
RUNTIME_ERRORS: tuple[type[BaseException], ...] = (
    ValueError,
    TypeError,
    OSError,
    KeyError,
    CheckpointError,
    yaml.YAMLError,
)

CHECKPOINT_NAME = "checkpoint.pt"  # in a training tool's --out DIR, with curves.png and card.json
CURVES_NAME = "checkpoint.png"
CARD_NAME = "card.json"


def named_paths(
    items: list[str],
    flag: str,
    parser: argparse.ArgumentParser,
    form: str = "NAME=FILE",
    stem_default: bool = False,
) -> list[tuple[str, str]]:
    """(name, path) for each ``NAME=PATH`` item given to ``flag``, in order. With
    ``stem_default`` a bare PATH is named by its file's stem. ``parser.error`` (exit status 2)
    naming the flag and the item where the name or the path is empty, or a name comes twice."""
    out: list[tuple[str, str]] = []
    for item in items:
        name, sep, path = item.partition("=")
        if not sep and stem_default:
            name, path = pathlib.Path(item).stem, item
        if not name or not path:
            parser.error(f"{flag} is '{item}', expected {form}")
        if any(name == seen for seen, _ in out):
            parser.error(f"{flag}: two are named '{name}'; write {form} with distinct names")
        out.append((name, path))
    return out


def add_model_argument(
    parser: argparse.ArgumentParser, help_text: str, required: bool = True, many: bool = True
) -> None:
    """``--model [NAME=]FILE``, repeatable when ``many``."""
    parser.add_argument(
        "--model",
        action="append" if many else "store",
        required=required,
        metavar="[NAME=]FILE",
        help=help_text,
    )


def models(args: argparse.Namespace, parser: argparse.ArgumentParser) -> list[tuple[str, str]]:
    """The ``--model`` items as (name, path), each bare FILE named by its stem."""
    items = args.model if isinstance(args.model, list) else [args.model]
    return named_paths(items, "--model", parser, "[NAME=]FILE", stem_default=True)


def single_model(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str:
    """The path of the one ``--model`` a tool takes (its name, if given, is not used)."""
    return models(args, parser)[0][1]


def out_dir(path: str | None) -> pathlib.Path | None:
    """``--out DIR``, made if missing (None when not given)."""
    if path is None:
        return None
    folder = pathlib.Path(path)
    if folder.exists() and not folder.is_dir():
        raise OSError(f"--out is '{path}', which is a file; expected a folder")
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def add_training_arguments(parser: argparse.ArgumentParser, flags: dict[str, type]) -> None:
    """What every training tool takes: ``--out DIR``, ``--config``, one flag per option in
    ``flags`` (name -> type; overrides the YAML), ``--device``, ``--no-resume``, ``--quiet``,
    ``--json``."""
    parser.add_argument(
        "--out",
        required=True,
        metavar="DIR",
        help=f"folder for {CHECKPOINT_NAME}, {CURVES_NAME} (curves) and {CARD_NAME}",
    )
    parser.add_argument("--config", help="YAML config; the option flags override it")
    for name, kind in flags.items():
        parser.add_argument("--" + name.replace("_", "-"), type=kind)
    parser.add_argument("--device", default="auto", help="auto, cpu or cuda[:N]")
    parser.add_argument("--no-resume", action="store_true", help="start over even if OUT has a run")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--json", action="store_true", help="one JSON line: the card's metrics")


def config_sections(path: str | None, *names: str) -> list[dict[str, Any]]:
    """The sections ``names`` of the YAML config at ``path`` (empty dicts when there is no file or
    no such section); an error names the file and a section that is not a mapping."""
    if not path:
        return [{} for _ in names]
    config = yaml.safe_load(pathlib.Path(path).read_text()) or {}
    if not isinstance(config, dict):
        raise ValueError(f"--config {path}: expected a mapping of sections, got {config!r}")
    sections = []
    for name in names:
        section = config.get(name) or {}
        if not isinstance(section, dict):
            raise ValueError(f"--config {path}: section '{name}' is {section!r}, not a mapping")
        sections.append(dict(section))
    return sections


def override(section: dict[str, Any], args: argparse.Namespace, flags: dict[str, type]) -> dict:
    """``section`` with every option flag that was given put over it."""
    for name in flags:
        if getattr(args, name) is not None:
            section[name] = getattr(args, name)
    return section


def finished_epochs(path: pathlib.Path) -> int:
    """Epochs a checkpoint at ``path`` has finished (0 when there is none)."""
    if not path.is_file():
        return 0
    return int(torch.load(path, map_location="cpu", weights_only=True).get("epoch", 0))


def write_card(folder: pathlib.Path, fields: dict[str, Any], indent: int = 2) -> pathlib.Path:
    """``card.json`` in ``folder``: the run record (command, commit, date, torch) and ``fields``."""
    path = folder / CARD_NAME
    path.write_text(json.dumps({**run_record(), **fields}, indent=indent) + "\n")
    return path


def report(args: argparse.Namespace, summary: dict[str, Any], text: str) -> None:
    """With ``--json`` one JSON line of ``summary`` on stdout, else ``text``."""
    print(json.dumps(summary) if args.json else text)


def add_device_argument(parser: argparse.ArgumentParser, default: str = "cpu") -> None:
    """``--device`` of an evaluation tool: where the network runs."""
    parser.add_argument(
        "--device", default=default, help=f"cpu, cuda[:N] or auto (default {default})"
    )


def device(args: argparse.Namespace, parser: argparse.ArgumentParser) -> str:
    """``--device`` checked: exit status 2 naming it when torch cannot use it."""
    try:
        return pick_device(args.device)
    except ValueError as error:
        parser.error(f"--device: {error}")
    raise AssertionError("unreachable")  # parser.error exits


def training_device(name: str) -> str:
    """This process's device for ``--device NAME`` (auto, cpu, cuda[:N]): under torchrun it
    joins the process group first (``distributed.setup``), and each process takes its own GPU."""
    return distributed.setup(pick_device(name))[1]


def is_main_process() -> bool:
    """Whether this process writes cards and prints the summary (rank 0, or no torchrun)."""
    return distributed.current().main


def run_tool(name: str, body: Callable[[], int], errors=RUNTIME_ERRORS) -> int:
    """``body()``'s exit status, or 1 with ``name: message`` on stderr for a runtime error; a
    process group ``body`` joined is left at the end."""
    try:
        return body()
    except errors as error:
        rank = distributed.current()
        where = f" (rank {rank.rank} of {rank.size})" if rank.active else ""
        print(f"{name}{where}: {error}", file=sys.stderr)
        return 1
    finally:
        distributed.teardown()
