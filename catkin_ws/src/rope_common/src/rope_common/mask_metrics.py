"""Rope masks of real photos: an ordered initial chain from a mask alone, the rope's width, and the
coverage and precision of a chain against the mask (used by rope_estimator_cpp's
eval_refine_photos and rope_learning_py's photo evaluations).

- ``skeleton_path``: the mask thinned to a one-pixel skeleton (OpenCV's Zhang-Suen thinning), its
  largest connected piece, the two skeleton ends farthest apart along it, and the longer of the
  walks from either that go straight on through every crossing to an end (so they follow loops;
  when neither is longer than the shortest skeleton path between the two, that path).
- ``rope_width_px``: the mask's area over its whole skeleton's length.
- ``coverage_precision``: coverage, the share of mask pixels within ``reach_px`` of the polyline;
  precision, the share of the points that lie on the mask.
- ``centre_line``: a reference centre line from a mask alone: ``skeleton_path`` smoothed over the
  rope's width (the skeleton's pixel steps taken out) at steps of one pixel.
- ``distance_to_line``: each point's distance to a polyline.
- ``clicked_start``: what a person clicking a few points along the rope gives: points at equal
  steps along the centre line, ends included, each moved by seeded Gaussian noise.
"""

from __future__ import annotations

import collections

import cv2
import numpy as np

NEIGHBOURS = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def skeleton_path(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """(x, y) pixels of the shortest skeleton path between the skeleton's two farthest ends, and
    the number of pixels of the whole skeleton."""
    skeleton = cv2.ximgproc.thinning(mask)
    count, labels = cv2.connectedComponents(skeleton, connectivity=8)
    if count < 2:
        raise ValueError("the mask has no skeleton (empty mask?)")
    largest = 1 + int(np.argmax(np.bincount(labels.ravel())[1:]))
    ys, xs = np.nonzero(labels == largest)
    pixels = set(zip(ys.tolist(), xs.tolist(), strict=True))

    def neighbours(p):
        return [(p[0] + dy, p[1] + dx) for dy, dx in NEIGHBOURS if (p[0] + dy, p[1] + dx) in pixels]

    def bfs(start):
        parent, order = {start: None}, collections.deque([start])
        last = start
        while order:
            last = order.popleft()
            for q in neighbours(last):
                if q not in parent:
                    parent[q] = last
                    order.append(q)
        return last, parent

    ends = [p for p in pixels if len(neighbours(p)) == 1] or [next(iter(pixels))]
    a, _ = bfs(ends[0])  # the farthest pixel from an end: one end of the longest path
    b, parent = bfs(a)
    path = [b]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    for end in (a, b):
        walked = straight_walk(end, neighbours, 3 * len(pixels))
        if walked is not None and len(walked) > len(path):
            path = walked
    return np.array([(x, y) for y, x in path], np.float64), int((skeleton > 0).sum())


def straight_walk(start, neighbours, limit):
    """From the skeleton end ``start``, always to the neighbour that turns least from the
    direction of the last 8 pixels (never back onto the last 4), through crossings straight on,
    until another end; None when it gets to none within ``limit`` pixels."""
    path = [start]
    while len(path) < limit:
        here = path[-1]
        if len(path) > 8 and len(neighbours(here)) == 1:
            return path
        recent = set(path[-5:])
        options = [q for q in neighbours(here) if q not in recent]
        if not options:
            return None
        back = path[max(0, len(path) - 9)]
        direction = np.array([here[0] - back[0], here[1] - back[1]], np.float64)
        if not direction.any():
            path.append(options[0])
            continue
        direction /= np.linalg.norm(direction)
        path.append(
            max(
                options,
                key=lambda q: np.dot(direction, (q[0] - here[0], q[1] - here[1]))
                / np.hypot(q[0] - here[0], q[1] - here[1]),
            )
        )
    return None


def along(path: np.ndarray, count: int) -> np.ndarray:
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    t = np.linspace(0.0, arc[-1], count)
    return np.stack([np.interp(t, arc, path[:, 0]), np.interp(t, arc, path[:, 1])], 1)


def coverage_precision(
    points: np.ndarray, mask: np.ndarray, reach_px: float
) -> tuple[float, float]:
    line = np.full(mask.shape, 255, np.uint8)
    cv2.polylines(line, [np.round(points).astype(np.int32).reshape(-1, 1, 2)], False, 0, 1)
    distance = cv2.distanceTransform(line, cv2.DIST_L2, 5)
    on_mask = mask > 0
    coverage = float((distance[on_mask] <= reach_px).mean())
    cols = np.clip(np.round(points[:, 0]).astype(int), 0, mask.shape[1] - 1)
    rows = np.clip(np.round(points[:, 1]).astype(int), 0, mask.shape[0] - 1)
    precision = float(on_mask[rows, cols].mean())
    return coverage, precision


def rope_width_px(mask: np.ndarray, skeleton_pixels: int) -> float:
    """The rope's width in pixels: the mask's area over its skeleton's length."""
    return float((mask > 0).sum()) / max(1.0, float(skeleton_pixels))


def read_mask(path) -> np.ndarray:
    """A mask file as 0 / 255 uint8; ValueError naming the file when it cannot be read."""
    mask = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if mask is None:
        raise ValueError(f"cannot read the mask {path}")
    return np.where(mask > 127, 255, 0).astype(np.uint8)


def centre_line(mask: np.ndarray) -> tuple[np.ndarray, float]:
    """The mask's centre line, (x, y) at steps of about one pixel, and the rope's width in pixels:
    ``skeleton_path`` averaged over a window of the width (ends held) and resampled."""
    path, skeleton_pixels = skeleton_path(mask)
    width = rope_width_px(mask, skeleton_pixels)
    half = max(1, int(round(width / 2)))
    if len(path) > 2 * half + 1:
        kernel = np.ones(2 * half + 1) / (2 * half + 1)
        padded = np.concatenate([np.repeat(path[:1], half, 0), path, np.repeat(path[-1:], half, 0)])
        path = np.stack([np.convolve(padded[:, k], kernel, mode="valid") for k in (0, 1)], 1)
    arc = np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))
    return along(path, max(2, int(np.ceil(arc)) + 1)), width


def distance_to_line(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance (pixels) to the polyline ``line`` (M >= 2 points)."""
    a, b = line[:-1][None], line[1:][None]
    p = np.asarray(points, np.float64)[:, None]
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1).min(1)


def clicked_start(
    line: np.ndarray, count: int, noise_px: float, rng: np.random.Generator
) -> np.ndarray:
    """``count`` points at equal steps along ``line``, ends included, each moved by Gaussian noise
    of ``noise_px`` pixels RMS (``noise_px / sqrt 2`` per axis)."""
    points = along(line, count)
    return points + rng.normal(0.0, noise_px / np.sqrt(2.0), points.shape)
