"""The unlabelled data of self-supervised finetuning: image sequences from HDF5, real photos
from a folder and their split, and the pixel rule of the 224 x 224 images."""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import cv2
import h5py
import numpy as np
import torch

from rope_common.dataset_files import check_dataset_file, check_states
from rope_common.topdown_camera import TopDownCamera
from rope_learning.perception.data import IMAGE_SIZE
from rope_learning.perception.inference import fit_image


@dataclass
class UnlabelledData:
    """Images (N, 224, 224, 3) uint8, the units Algorithm 1 draws (tuples of frame indices: pairs
    of neighbouring frames, or single photos), a name per image, and the true states in normalised
    coordinates where known (simulated sequences; for evaluation only)."""

    images: torch.Tensor
    units: list[tuple[int, ...]]
    names: list[str]
    truth: torch.Tensor | None = None

    def __len__(self) -> int:
        return len(self.images)


def load_sequences(path: str | pathlib.Path, limit: int | None = None) -> UnlabelledData:
    """A ``generate_dataset --kind dynamics`` file with images: every frame of every sequence,
    and the pairs (t, t + 1) within each. ``limit`` keeps the first sequences. Raises ValueError
    naming the file and the field when it is not one."""
    path = pathlib.Path(path)
    check_dataset_file(path, "dynamics")
    with h5py.File(path, "r") as f:
        if "images" not in f or "states" not in f:
            raise ValueError(f"data file {path} has no 'images' or no 'states' dataset")
        images, states = f["images"], f["states"]
        if images.ndim != 5 or images.shape[2:] != (IMAGE_SIZE, IMAGE_SIZE, 3):
            raise ValueError(
                f"data file {path}: images has shape {images.shape}, expected sequences "
                f"(N, T + 1, {IMAGE_SIZE}, {IMAGE_SIZE}, 3) (generate_dataset --kind dynamics "
                "without --no-images)"
            )
        count = len(images) if limit is None else min(limit, len(images))
        frames = images.shape[1]
        array = np.asarray(images[:count]).reshape(-1, IMAGE_SIZE, IMAGE_SIZE, 3)
        truth = np.asarray(states[:count], np.float32)
        check_states(path, "states", truth)
        truth = truth.reshape(-1, 65, 2)
        camera = TopDownCamera(float(f.attrs.get("camera_workspace_m", 1.0)), IMAGE_SIZE)
    units = [(s * frames + t, s * frames + t + 1) for s in range(count) for t in range(frames - 1)]
    names = [f"{path.stem}:{s}:{t}" for s in range(count) for t in range(frames)]
    return UnlabelledData(
        torch.from_numpy(array),
        units,
        names,
        camera.table_to_normalized(torch.from_numpy(truth)).float(),
    )


def photo_paths(folder: str | pathlib.Path) -> list[pathlib.Path]:
    """The photos of a folder like ../shared/data/real_ropes_mbest_s1 (images/imgN.jpg), in the
    order of N; any other images (png, jpg) of ``folder`` or ``folder/images`` by name."""
    folder = pathlib.Path(folder)
    if not folder.is_dir():
        raise ValueError(f"photo folder {folder} is not a folder")
    root = folder / "images" if (folder / "images").is_dir() else folder
    found = [p for p in root.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png")]
    if not found:
        raise ValueError(f"no .jpg or .png images in {root}")

    def key(p: pathlib.Path):
        digits = "".join(c for c in p.stem if c.isdigit())
        return (int(digits) if digits else -1, p.name)

    return sorted(found, key=key)


def split_photos(paths: list[pathlib.Path], part: str) -> list[pathlib.Path]:
    """``train``: four photos of every five (by position in the sorted list); ``heldout``: the
    fifth (positions 4, 9, 14, ...); ``all``: every photo."""
    if part == "all":
        return list(paths)
    if part not in ("train", "heldout"):
        raise ValueError(f"photo split is '{part}', expected train, heldout or all")
    return [p for i, p in enumerate(paths) if (i % 5 == 4) == (part == "heldout")]


def load_photos(paths: list[pathlib.Path]) -> UnlabelledData:
    """Photos of any size fitted to 224 x 224 as ``estimate_image`` fits them, one unit each."""
    images = []
    for path in paths:
        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ValueError(f"cannot read the image {path}")
        fitted, _ = fit_image(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
        images.append(fitted)
    return UnlabelledData(
        torch.from_numpy(np.stack(images)),
        [(i,) for i in range(len(images))],
        [str(p) for p in paths],
    )


def concatenate(parts: list[UnlabelledData]) -> UnlabelledData:
    """One data set of several; its truth only when every part has one."""
    if not parts:
        raise ValueError("no unlabelled data given")
    offsets = np.cumsum([0] + [len(p) for p in parts])
    units = [
        tuple(int(i + o) for i in u) for p, o in zip(parts, offsets, strict=False) for u in p.units
    ]
    truth = torch.cat([p.truth for p in parts]) if all(p.truth is not None for p in parts) else None
    return UnlabelledData(
        torch.cat([p.images for p in parts]),
        units,
        [n for p in parts for n in p.names],
        truth,
    )


_IMAGE_CAMERA = TopDownCamera(1.0, IMAGE_SIZE)  # the pixel rule only: it ignores the workspace


def to_pixels(points: torch.Tensor) -> torch.Tensor:
    """Normalised image coordinates -> pixels of the 224 x 224 image (TopDownCamera's rule)."""
    return _IMAGE_CAMERA.normalized_to_pixel(points)


def to_normalized(pixels: torch.Tensor) -> torch.Tensor:
    """Pixels of the 224 x 224 image -> normalised image coordinates (the inverse of to_pixels)."""
    return _IMAGE_CAMERA.pixel_to_normalized(pixels)
