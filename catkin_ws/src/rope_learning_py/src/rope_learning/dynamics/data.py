"""Dynamics datasets from panda_bullet_sim's ``generate_dataset --kind dynamics`` (HDF5).

A file (or its shard index) holds ``states`` [N, T + 1, 65, 2] (metres, table frame),
``action_node`` [N, T] and ``action_delta`` [N, T, 2]. Splits go by shard: whole shards of
sequences, never parts of one sequence, land in validation, so no validation step shares a rope
with a training step.
"""

from __future__ import annotations

import math
import pathlib
from dataclasses import dataclass

import h5py
import numpy as np
import torch

from rope_common.dataset_files import (
    DatasetFileError,
    check_action_nodes,
    check_dataset_file,
    check_states,
)

# A dataset file that is not a dynamics dataset; the text names the file and the field.
DatasetError = DatasetFileError


@dataclass
class DynamicsSequences:
    states: torch.Tensor  # (N, T + 1, 65, 2) float32, metres
    grasp_nodes: torch.Tensor  # (N, T) int64
    displacements_m: torch.Tensor  # (N, T, 2) float32

    @property
    def num_sequences(self) -> int:
        return int(self.states.shape[0])

    @property
    def steps(self) -> int:
        return int(self.grasp_nodes.shape[1])

    def subset(self, index) -> DynamicsSequences:
        index = torch.as_tensor(index, dtype=torch.long)
        return DynamicsSequences(
            self.states[index], self.grasp_nodes[index], self.displacements_m[index]
        )

    def windows(self, length: int) -> torch.Tensor:
        """All (sequence, first step) pairs that have ``length`` actions after them, (M, 2)."""
        if not 1 <= length <= self.steps:
            raise ValueError(f"window length is {length}, expected 1..{self.steps}")
        seq = torch.arange(self.num_sequences).repeat_interleave(self.steps - length + 1)
        first = torch.arange(self.steps - length + 1).repeat(self.num_sequences)
        return torch.stack([seq, first], 1)


def load_sequences(path: str | pathlib.Path) -> tuple[DynamicsSequences, dict]:
    """Reads a dynamics dataset into memory: (sequences, file attributes)."""
    path = pathlib.Path(path)
    check_dataset_file(path, "dynamics")
    try:
        with h5py.File(path, "r") as f:
            for name in ("states", "action_node", "action_delta"):
                if name not in f:
                    raise DatasetError(
                        f"dataset {path} has no '{name}' (is it a --kind dynamics file?)"
                    )
            states = np.asarray(f["states"], dtype=np.float32)
            nodes = np.asarray(f["action_node"], dtype=np.int64)
            deltas = np.asarray(f["action_delta"], dtype=np.float32)
            attrs = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
    except OSError as error:
        raise DatasetError(f"dataset {path} cannot be read: {error}") from error
    n, t = nodes.shape
    if states.shape != (n, t + 1, 65, 2) or deltas.shape != (n, t, 2):
        raise DatasetError(
            f"dataset {path}: states {states.shape}, action_node {nodes.shape}, action_delta "
            f"{deltas.shape} do not fit (N, T + 1, 65, 2), (N, T), (N, T, 2)"
        )
    check_states(path, "states", states)
    check_states(path, "action_delta", deltas)
    check_action_nodes(path, nodes)
    return (
        DynamicsSequences(
            torch.from_numpy(states), torch.from_numpy(nodes), torch.from_numpy(deltas)
        ),
        attrs,
    )


def split_by_shard(
    num_sequences: int, shard_size: int, validation_fraction: float
) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) sequence indices: the last ceil(fraction * shards) shards validate."""
    shards = math.ceil(num_sequences / shard_size)
    val_shards = math.ceil(validation_fraction * shards) if validation_fraction > 0 else 0
    if val_shards >= shards:
        raise ValueError(
            f"validation_fraction {validation_fraction} leaves no training shard of {shards}"
        )
    first_val = (shards - val_shards) * shard_size
    index = np.arange(num_sequences)
    return index[index < first_val], index[index >= first_val]


def fraction_of(index: np.ndarray, fraction: float, seed: int) -> np.ndarray:
    """A seeded subset of whole sequences, ``fraction`` in (0, 1], at least one sequence."""
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f"fraction is {fraction}, expected a value in (0, 1]")
    count = max(1, round(fraction * len(index)))
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(index, size=count, replace=False))
