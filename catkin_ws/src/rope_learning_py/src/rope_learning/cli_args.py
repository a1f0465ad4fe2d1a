"""Command-line arguments shared by the evaluation tools."""

from __future__ import annotations

import argparse
import pathlib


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


__all__ = ["named_paths"]
