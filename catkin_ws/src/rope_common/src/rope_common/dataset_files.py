"""Checks of panda_bullet_sim's dataset files (``generate_dataset``) before a tool reads them.

A dataset of several shards is an index file whose datasets are HDF5 virtual datasets mapping
each shard file's. HDF5 fills a virtual dataset's missing sources with zeros, silently, so a
deleted or truncated shard would read as ropes at the origin: ``check_dataset_file`` opens every
source first and compares its settings with the index's. Every error names the file and the
field (a ValueError subclass, so a tool's usual handling of bad input exits 1 with it).
"""

from __future__ import annotations

import pathlib

import h5py
import numpy as np

NUM_POINTS = 65

# What a shard must share with its index: the settings it was made with.
SHARD_SETTINGS = (
    "generator",
    "kind",
    "domain",
    "real_without",
    "seed",
    "total_count",
    "shard_size",
    "length_min_m",
    "length_max_m",
    "steps",
    "displacement_min_m",
    "displacement_max_m",
    "rope_params_yaml",
    "camera_workspace_m",
    "camera_size_px",
)


class DatasetFileError(ValueError):
    """A dataset file that cannot be used; the text names the file and the field."""


def _attribute(attrs, name):
    value = attrs.get(name)
    if isinstance(value, bytes):
        return value.decode()
    if isinstance(value, np.generic):
        return value.item()
    return value


def check_dataset_file(path: str | pathlib.Path, kind: str | None = None) -> None:
    """Raises DatasetFileError unless ``path`` is a readable dataset file whose shards (when it
    is an index) all exist, open, hold the items the index maps from them and were made with the
    index's settings; ``kind`` (perception or dynamics), when given, must be the file's."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise DatasetFileError(f"dataset {path} does not exist")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise DatasetFileError(f"dataset {path} cannot be read as HDF5: {error}") from error
    with f:
        found = _attribute(f.attrs, "kind")
        if kind is not None and found is not None and found != kind:
            raise DatasetFileError(f"dataset {path}: kind is '{found}', expected '{kind}'")
        sources: dict[pathlib.Path, list[tuple[str, int]]] = {}
        for dataset in f.values():
            if not isinstance(dataset, h5py.Dataset) or not dataset.is_virtual:
                continue
            for source in dataset.virtual_sources():
                start, end = source.vspace.get_select_bounds()
                shard = path.parent / source.file_name
                sources.setdefault(shard, []).append((source.dset_name, end[0] - start[0] + 1))
        for shard, mapped in sources.items():
            _check_shard(path, f.attrs, shard, mapped)


def _check_shard(index_path, index_attrs, shard, mapped) -> None:
    if not shard.is_file():
        raise DatasetFileError(f"dataset {index_path}: its shard {shard} does not exist")
    try:
        s = h5py.File(shard, "r")
    except OSError as error:
        raise DatasetFileError(
            f"dataset {index_path}: its shard {shard} cannot be read (truncated?): {error}"
        ) from error
    with s:
        for key in SHARD_SETTINGS:
            want, got = _attribute(index_attrs, key), _attribute(s.attrs, key)
            if want != got:
                raise DatasetFileError(
                    f"dataset {index_path}: shard {shard} has {key} {got!r}, the index {want!r} "
                    "(a shard of another dataset)"
                )
        for name, count in mapped:
            if name not in s:
                raise DatasetFileError(f"dataset {index_path}: shard {shard} has no '{name}'")
            try:
                held = s[name].shape[0]
                if held >= count:
                    s[name][count - 1]  # reads the last item the index maps
            except OSError as error:
                raise DatasetFileError(
                    f"dataset {index_path}: shard {shard} '{name}' cannot be read (truncated?): "
                    f"{error}"
                ) from error
            if held < count:
                raise DatasetFileError(
                    f"dataset {index_path}: shard {shard} '{name}' holds {held} items, the index "
                    f"maps {count}"
                )


def check_states(path, name: str, states: np.ndarray) -> None:
    """Raises DatasetFileError naming the first item of ``states`` that is not finite."""
    bad = ~np.isfinite(states).reshape(len(states), -1).all(axis=1)
    if bad.any():
        raise DatasetFileError(
            f"dataset {path}: '{name}' of item {int(np.argmax(bad))} holds NaN or Inf "
            f"({int(bad.sum())} items in all)"
        )


def check_action_nodes(path, nodes: np.ndarray) -> None:
    """Raises DatasetFileError naming the first ``action_node`` outside 0..64."""
    bad = (nodes < 0) | (nodes >= NUM_POINTS)
    if bad.any():
        where = np.argwhere(bad)[0]
        raise DatasetFileError(
            f"dataset {path}: 'action_node' of item {int(where[0])} step {int(where[1])} is "
            f"{int(nodes[tuple(where)])}, expected 0..{NUM_POINTS - 1}"
        )
