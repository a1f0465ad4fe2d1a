"""Perception data: the simulator's HDF5 files (``generate_dataset --kind perception``) in memory,
splits by shard file, and the label-preserving augmentations (the eight flips and quarter turns of
the square image, with the points moved the same way; and, optionally, appearance changes that
leave the points where they are: ``appearance_batch``).

Images stay uint8 (B, 224, 224, 3); points are in the network's normalised image coordinates.
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import h5py
import numpy as np
import torch

from rope_common.dataset_files import check_dataset_file, check_states
from rope_common.topdown_camera import TopDownCamera

IMAGE_SIZE = 224


@dataclass
class PerceptionData:
    images: torch.Tensor  # uint8 (N, 224, 224, 3)
    points: torch.Tensor  # float32 (N, 65, 2), normalised image coordinates
    camera: TopDownCamera
    shard_size: int

    def __len__(self) -> int:
        return len(self.images)

    def subset(self, index: np.ndarray | torch.Tensor) -> PerceptionData:
        index = torch.as_tensor(index, dtype=torch.long)
        return PerceptionData(self.images[index], self.points[index], self.camera, self.shard_size)


def load_perception(path: str | pathlib.Path, limit: int | None = None) -> PerceptionData:
    """Reads a perception file (or the virtual file joining its shards); ``limit`` keeps the first
    items. Raises ValueError naming the file and the field when it is not one."""
    path = pathlib.Path(path)
    check_dataset_file(path, "perception")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise ValueError(f"data file {path} cannot be read as HDF5: {error}") from error
    with f:
        for key in ("images", "states"):
            if key not in f:
                raise ValueError(f"data file {path} has no '{key}' dataset")
        images, states = f["images"], f["states"]
        if images.ndim != 4 or images.shape[1:] != (IMAGE_SIZE, IMAGE_SIZE, 3):
            raise ValueError(
                f"data file {path}: images has shape {images.shape}, expected "
                f"(N, {IMAGE_SIZE}, {IMAGE_SIZE}, 3) (a dynamics file? use --kind perception)"
            )
        if states.ndim != 3 or states.shape[1:] != (65, 2):
            raise ValueError(
                f"data file {path}: states has shape {states.shape}, expected (N, 65, 2)"
            )
        count = len(images) if limit is None else min(limit, len(images))
        workspace = float(f.attrs.get("camera_workspace_m", 1.0))
        size = int(f.attrs.get("camera_size_px", IMAGE_SIZE))
        if size != IMAGE_SIZE:
            raise ValueError(f"data file {path}: camera_size_px is {size}, expected {IMAGE_SIZE}")
        shard_size = int(f.attrs.get("shard_size", count))
        image_array = np.empty((count, IMAGE_SIZE, IMAGE_SIZE, 3), np.uint8)
        for first in range(0, count, 1000):
            image_array[first : first + 1000] = images[first : min(first + 1000, count)]
        state_array = np.asarray(states[:count], np.float32)
    check_states(path, "states", state_array)
    camera = TopDownCamera(workspace, IMAGE_SIZE)
    points = camera.table_to_normalized(torch.from_numpy(state_array))
    return PerceptionData(torch.from_numpy(image_array), points.float(), camera, shard_size)


def concatenate(parts: list[PerceptionData]) -> PerceptionData:
    """Several datasets as one (the first one's shard size); their cameras must agree."""
    first = parts[0]
    for part in parts[1:]:
        if part.camera.workspace_m != first.camera.workspace_m:
            raise ValueError(
                f"camera_workspace_m is {part.camera.workspace_m} in one data file and "
                f"{first.camera.workspace_m} in another: they cannot be trained on together"
            )
    return PerceptionData(
        torch.cat([p.images for p in parts]),
        torch.cat([p.points for p in parts]),
        first.camera,
        first.shard_size,
    )


def split_by_file(
    count: int, shard_size: int, validation_shards: int
) -> tuple[np.ndarray, np.ndarray]:
    """Training and validation indices: the last ``validation_shards`` shard files validate."""
    shards = max(1, -(-count // max(1, shard_size)))
    if validation_shards >= shards:
        raise ValueError(
            f"validation_shards is {validation_shards}, but the data has only {shards} "
            "shard file(s)"
        )
    boundary = (shards - validation_shards) * shard_size if validation_shards > 0 else count
    index = np.arange(count)
    return index[:boundary], index[boundary:]


def dihedral(
    images: torch.Tensor, points: torch.Tensor, op: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """One of the 8 symmetries of the square (op 0..7: ``op % 4`` quarter turns counter-clockwise
    as seen on screen, then a left-right flip when ``op >= 4``) applied to images (B, H, W, 3) and
    normalised points (B, N, 2) alike."""
    turns, flip = op % 4, op >= 4
    if turns:
        images = torch.rot90(images, turns, dims=(1, 2))
        for _ in range(turns):
            # A counter-clockwise quarter turn on screen (y down): (x, y) -> (y, -x).
            points = torch.stack([points[..., 1], -points[..., 0]], -1)
    if flip:
        images = images.flip(2)
        points = torch.stack([-points[..., 0], points[..., 1]], -1)
    return images, points


def undo_dihedral(points: torch.Tensor, op: int) -> torch.Tensor:
    """Normalised points (..., N, 2) found in an image transformed by ``dihedral(op)``, mapped
    back to the untransformed image (the inverse of dihedral's point transform)."""
    turns, flip = op % 4, op >= 4
    if flip:
        points = torch.stack([-points[..., 0], points[..., 1]], -1)
    for _ in range((4 - turns) % 4):
        points = torch.stack([points[..., 1], -points[..., 0]], -1)
    return points


def augment_batch(
    images: torch.Tensor, points: torch.Tensor, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Each image of the batch through a random one of the 8 symmetries."""
    ops = torch.randint(8, (len(images),), generator=generator)
    out_images, out_points = images.clone(), points.clone()
    for op in range(1, 8):
        chosen = (ops == op).nonzero().flatten()
        if len(chosen):
            out_images[chosen], out_points[chosen] = dihedral(images[chosen], points[chosen], op)
    return out_images, out_points


def draw_arm(image: np.ndarray, rope_pixels: np.ndarray, rng: np.random.Generator) -> None:
    """The arm as the top-down camera sees it, drawn into ``image`` (H, W, 3) uint8 in place: a
    light capsule 18-34 px wide from beyond the border to an end that lies on a rope pixel (of
    ``rope_pixels`` (K, 2), jittered by up to 6 px) with probability 0.7 where there is one,
    anywhere otherwise, over its shadow (the capsule shifted by 6-16 px, blurred, darkening the
    table by 25-55 %)."""
    import cv2

    size = image.shape[0]
    if len(rope_pixels) and rng.random() < 0.7:
        end = rope_pixels[int(rng.integers(len(rope_pixels)))] + rng.uniform(-6, 6, 2)
    else:
        end = rng.uniform(0, size, 2)
    angle = rng.uniform(0, 2 * np.pi)
    start = end + 2 * size * np.array([np.cos(angle), np.sin(angle)])
    width = int(rng.integers(18, 35))
    shift_angle = rng.uniform(0, 2 * np.pi)
    shift = rng.uniform(6, 16) * np.array([np.cos(shift_angle), np.sin(shift_angle)])
    shadow = np.zeros(image.shape[:2], np.float32)
    cv2.line(shadow, _pixel(start + shift), _pixel(end + shift), 1.0, width + 4, cv2.LINE_AA)
    shadow = cv2.GaussianBlur(shadow, (0, 0), float(rng.uniform(3, 7)))
    darkened = image * (1.0 - rng.uniform(0.25, 0.55) * shadow[..., None])
    image[:] = darkened.round().clip(0, 255).astype(np.uint8)
    shade = rng.integers(205, 251) + rng.integers(-8, 9, 3)
    colour = tuple(int(c) for c in np.clip(shade, 0, 255))
    cv2.line(image, _pixel(start), _pixel(end), colour, width, cv2.LINE_AA)


def _pixel(point: np.ndarray) -> tuple[int, int]:
    return int(round(float(point[0]))), int(round(float(point[1])))


def hsv_to_rgb(hsv: torch.Tensor) -> torch.Tensor:
    """(..., 3) hue, saturation, value in [0, 1] -> (..., 3) RGB in [0, 1]."""
    h, sat, val = hsv.unbind(-1)
    k = torch.stack([(5.0 + 6.0 * h) % 6.0, (3.0 + 6.0 * h) % 6.0, (1.0 + 6.0 * h) % 6.0], -1)
    ramp = torch.minimum(k, 4.0 - k).clamp(0.0, 1.0)
    return val[..., None] * (1.0 - sat[..., None] * ramp)


def table_and_rope_colours(
    count: int, generator: torch.Generator, tries: int = 20
) -> tuple[torch.Tensor, torch.Tensor]:
    """Colours (count, 1, 1, 3) in [0, 1] of a table and of a rope that stands out from it, drawn
    as the simulator's real domain draws them: the table of any hue, saturation up to 0.35, dark
    (value 0.15-0.4) three times in ten and light (0.6-1) otherwise; the rope of any hue,
    saturation 0.4-1 and value 0.3-1, the first of ``tries`` draws at least 90 / 255 from the
    table (the last draw if none is)."""
    u = torch.rand(count, 4, generator=generator)
    dark = torch.rand(count, generator=generator) < 0.3
    value = torch.where(dark, 0.15 + 0.25 * u[:, 2], 0.6 + 0.4 * u[:, 3])
    table = hsv_to_rgb(torch.stack([u[:, 0], 0.35 * u[:, 1], value], -1))  # (count, 3)
    r = torch.rand(count, tries, 3, generator=generator)
    rope = hsv_to_rgb(torch.stack([r[..., 0], 0.4 + 0.6 * r[..., 1], 0.3 + 0.7 * r[..., 2]], -1))
    far = (rope - table[:, None]).norm(dim=-1) > 90.0 / 255.0  # (count, tries)
    first = torch.where(far.any(1), far.int().argmax(1), torch.full((count,), tries - 1))
    chosen = rope[torch.arange(count), first]
    return table[:, None, None, :], chosen[:, None, None, :]


def appearance_batch(
    images: torch.Tensor, generator: torch.Generator, scene: bool = True
) -> torch.Tensor:
    """Appearance changes that keep every label right, for pretraining a network that must later
    see other scenes than the plain renders: per image, with probability 0.7 the rope and the
    table recoloured independently (``table_and_rope_colours``), with probability 0.5 patches of
    the rope in a second colour, a smooth texture (up to 30 %), a random permutation of the colour
    channels, with probability 0.25 the negative (white table -> black, red rope -> cyan), a gain
    in [0.5, 1.2] and an offset in [-0.25, 0.15] per channel, a brightness ramp across the image
    (0.6-1.0 at its ends), 0-3 flat-coloured rectangles and ellipses (distractors; they may cover
    the rope, which stays labelled, as under the arm), with probability 0.15 a light bar 8-16 px
    wide across the image, with probability 0.6 an arm (``draw_arm``: a wide light capsule from
    beyond the border, its end on the rope seven times in ten, over its soft shadow), and
    Gaussian noise (sigma up to 0.04). ``scene`` False: no recolouring and no arm, the bar with
    probability 0.3 (the augmentation before them, draw for draw). uint8 in and out."""
    import cv2

    count = len(images)

    def uniform(low, high, *shape):
        return low + (high - low) * torch.rand(*shape, generator=generator)

    def smooth_field(cells: int) -> torch.Tensor:
        grid = torch.rand(count, 1, cells, cells, generator=generator) * 2.0 - 1.0
        field = torch.nn.functional.interpolate(
            grid, size=(IMAGE_SIZE, IMAGE_SIZE), mode="bicubic", align_corners=False
        )
        return field[:, 0, :, :, None]  # (B, H, W, 1)

    rope = (images[..., 0].int() - images[..., 1].int() > 60)[..., None]  # (B, H, W, 1)
    # (u, v) of each image's rope pixels, where the arm's end is put
    rope_pixels = [np.argwhere(m[..., 0].numpy())[:, ::-1] for m in rope] if scene else []
    base = images.float() / 255.0
    brightness = base[..., :1]
    # Rope and table recoloured independently, as the real domain draws them: the plain render's
    # green channel (1 on the white table, 30 / 255 on the red rope) is how much of each pixel is
    # rope, antialiased edges included.
    if scene:
        ropeness = ((1.0 - base[..., 1:2]) / (1.0 - 30.0 / 255.0)).clamp(0.0, 1.0)
        table_rgb, rope_rgb = table_and_rope_colours(count, generator)
        recoloured = ropeness * rope_rgb + (1.0 - ropeness) * table_rgb
        recolour = (torch.rand(count, generator=generator) < 0.7)[:, None, None, None]
        base = torch.where(recolour, recoloured, base)
    second = uniform(0.0, 1.0, count, 1, 1, 3) * brightness
    two_tone = (torch.rand(count, generator=generator) < 0.5)[:, None, None, None]
    patches = smooth_field(10) > 0
    base = torch.where(rope & two_tone & patches, second, base)
    texture = uniform(0.0, 0.3, count, 1, 1, 1) * smooth_field(6)
    base = (base * (1.0 + texture)).clamp(0.0, 1.0)
    images = base.mul(255.0).round().to(torch.uint8)

    perms = [torch.randperm(3, generator=generator).tolist() for _ in range(count)]
    x = torch.stack([images[i][..., perms[i]] for i in range(count)]).float() / 255.0
    negative = torch.rand(count, generator=generator) < 0.25
    x = torch.where(negative[:, None, None, None], 1.0 - x, x)
    x = x * uniform(0.5, 1.2, count, 1, 1, 3) + uniform(-0.25, 0.15, count, 1, 1, 3)
    angle = uniform(0.0, 2 * np.pi, count)
    ramp_low = uniform(0.6, 1.0, count)
    axis = torch.linspace(-1.0, 1.0, IMAGE_SIZE)
    yy, xx = torch.meshgrid(axis, axis, indexing="ij")
    along = xx[None] * torch.cos(angle)[:, None, None] + yy[None] * torch.sin(angle)[:, None, None]
    ramp = ramp_low[:, None, None] + (1.0 - ramp_low[:, None, None]) * (along + 1.0) / 2.0
    x = x * ramp[..., None]
    out = x.clamp(0.0, 1.0).mul(255.0).round().to(torch.uint8).numpy().copy()
    rng = np.random.default_rng(int(torch.randint(2**31 - 1, (1,), generator=generator)))
    for index, image in enumerate(out):
        for _ in range(int(rng.integers(0, 4))):
            colour = tuple(int(c) for c in rng.integers(0, 256, 3))
            centre = tuple(int(c) for c in rng.integers(0, IMAGE_SIZE, 2))
            size = tuple(int(c) for c in rng.integers(6, 30, 2))
            if rng.random() < 0.5:
                cv2.ellipse(image, centre, size, float(rng.uniform(0, 180)), 0, 360, colour, -1)
            else:
                corner = (centre[0] + size[0], centre[1] + size[1])
                cv2.rectangle(image, centre, corner, colour, -1)
        if scene and rng.random() < 0.6:
            draw_arm(image, rope_pixels[index], rng)
        if rng.random() < (0.15 if scene else 0.3):
            ends = rng.integers(0, IMAGE_SIZE, 4)
            shade = int(rng.integers(200, 256))
            cv2.line(
                image,
                (int(ends[0]), int(ends[1])),
                (int(ends[2]), int(ends[3])),
                (shade, shade, shade),
                int(rng.integers(8, 17)),
                cv2.LINE_AA,
            )
    # Noise: one field per batch, rolled by a random offset for each image (cheaper than a field
    # per image, and no two images of a batch share it where they overlap).
    field = torch.randn(IMAGE_SIZE, IMAGE_SIZE, 3, generator=generator)
    shifts = torch.randint(IMAGE_SIZE, (count, 2), generator=generator).tolist()
    noise = torch.stack([torch.roll(field, (a, b), (0, 1)) for a, b in shifts])
    x = torch.from_numpy(out).float() / 255.0
    x = x + uniform(0.0, 0.04, count, 1, 1, 1) * noise
    return x.clamp(0.0, 1.0).mul(255.0).round().to(torch.uint8)
