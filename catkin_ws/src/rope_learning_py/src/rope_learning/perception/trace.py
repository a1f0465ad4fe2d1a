"""Tracing a rope through the dense maps of the ``trace`` head (``rope_learning.perception.dense``):
from one end to the other, straight on through crossings, then resampled by arc length.

The walk, in cells of the maps, for a batch of images at once:

1. Ends: the end heatmap's peaks (3 x 3 local maxima above ``end_threshold``, at least
   ``end_separation`` cells apart), each moved to its neighbourhood's weighted centre. The walk
   starts at the strongest (with too few peaks: the heatmap's largest cell).
2. First heading: from the start towards the centre of the mask within ``start_radius`` cells.
3. Steps of ``step`` cells: among headings turned by up to ``max_turn_deg`` from the last one, the
   one with the best score: the mean mask probability ``lookahead`` steps ahead, plus
   ``direction_weight`` times the agreement with the direction field at the next point (the doubled
   angle's dot product, which is short where strands cross and so decides nothing there), minus
   ``turn_weight`` times the squared turn (radians). Straight on wins where the image does not
   say otherwise: through a crossing, the rope goes on as it came. Where the field is clear
   (longer than ``centre_min_field``), the new point is moved across the heading to the centre of
   the mask's profile.
4. The walk ends on reaching another end peak (after ``min_length`` cells), when the mask ahead is
   gone (below ``stop_probability``), or after ``max_length`` cells. A walk that does not end at
   another peak is walked again from the other end as well, and the one that reaches a peak (or
   else the longer) is kept.
5. The walk is resampled to 65 points evenly along its arc length.

``TraceResult.status`` says how each walk ended, so that failures can be counted: ``end`` (it
reached the other end's peak), ``mask`` (the mask ran out first), ``length`` (``max_length``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from rope_learning.perception.chains import interpolate_chain, orient_like


@dataclass
class TraceOptions:
    # Steps of 2.5 cells, 2 steps ahead: on the validation shard (300 images, the shipped model)
    # 40.4 mm RMS seeded at 13.7 ms per image, against 41.3 mm at 29.8 ms for steps of 1 cell,
    # 3 ahead (batch 1, one core).
    step: float = 2.5
    lookahead: int = 2
    max_turn_deg: float = 90.0
    headings: int = 19
    sharp_turn_deg: float = 170.0
    direction_weight: float = 0.5
    turn_weight: float = 0.15
    # The place along the rope (maps with a fifth channel): headings whose samples ahead are
    # further than place_tolerance from where the walk should be by now lose place_weight times
    # the excess; the walk's own place is followed with place_smoothing per step.
    place_weight: float = 4.0
    place_tolerance: float = 0.03
    place_smoothing: float = 0.3
    visited_weight: float = 0.6
    # A dead end that is not an end (its end probability below end_threshold, the walk shorter
    # than its minimum): the rope folded back onto itself, both strands in the same cells. The
    # walk turns back over its own cells, without the visited penalty for fold_free_steps steps.
    fold_free_steps: int = 8
    visited_delay: int = 2
    centre_min_field: float = 0.6
    centre_gain: float = 0.7
    # End peaks: local maxima of the end heatmap above end_threshold (0.7: two peaks in the median
    # on the validation shard with a trained network; 0.3 gave six, along the rope and at kinks).
    end_threshold: float = 0.7
    end_separation: float = 3.0
    start_radius: float = 3.0
    stop_probability: float = 0.3
    min_length: float = 8.0
    # The rope's length is estimated from the mask's area (cells above one half) divided by
    # mask_cells_per_length (1.75 for the training targets' mask radius of 0.9 cells: measured on
    # their 300 first images, 5 % spread); a walk may end at an end peak only after
    # min_length_fraction of it.
    mask_cells_per_length: float = 1.75
    min_length_fraction: float = 0.7
    end_reach: float = 1.5
    max_length: float = 180.0
    points: int = 65


@dataclass
class TraceResult:
    points: np.ndarray  # (B, 65, 2), in cells (x, y)
    status: list[str] = field(default_factory=list)
    length_cells: np.ndarray | None = None


def bilinear(maps: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Samples maps (B, H, W) at cell coordinates x, y (B, ...) (cell (i, j) centred at (j, i));
    outside the map the nearest edge value."""
    batch, height, width = maps.shape
    shape = x.shape
    x = np.clip(x.reshape(batch, -1), 0.0, width - 1.0)
    y = np.clip(y.reshape(batch, -1), 0.0, height - 1.0)
    x0 = np.minimum(np.floor(x).astype(np.int64), width - 2)
    y0 = np.minimum(np.floor(y).astype(np.int64), height - 2)
    fx, fy = x - x0, y - y0
    flat = maps.reshape(batch, -1)
    base = y0 * width + x0
    take = np.take_along_axis
    v00, v01 = take(flat, base, 1), take(flat, base + 1, 1)
    v10, v11 = take(flat, base + width, 1), take(flat, base + width + 1, 1)
    top = v00 + fx * (v01 - v00)
    bottom = v10 + fx * (v11 - v10)
    return (top + fy * (bottom - top)).reshape(shape)


def sample(fields: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """:func:`bilinear` for C maps at once: fields (B, H, W, C), x, y (B, ...) -> (B, ..., C)."""
    batch, height, width, channels = fields.shape
    shape = x.shape
    x = np.minimum(np.maximum(x.reshape(batch, -1), 0.0), width - 1.0)
    y = np.minimum(np.maximum(y.reshape(batch, -1), 0.0), height - 1.0)
    x0 = np.minimum(x.astype(np.int64), width - 2)  # x >= 0: truncation is the floor
    y0 = np.minimum(y.astype(np.int64), height - 2)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    flat = fields.reshape(batch, height * width, channels)
    rows = np.arange(batch)[:, None]
    base = y0 * width + x0
    v00, v01 = flat[rows, base], flat[rows, base + 1]
    v10, v11 = flat[rows, base + width], flat[rows, base + width + 1]
    top = v00 + fx * (v01 - v00)
    bottom = v10 + fx * (v11 - v10)
    return (top + fy * (bottom - top)).reshape(*shape, channels)


MASK, HEAT, COS2, SIN2, PLACE, VISITED = range(6)


def mask_branches(mask: np.ndarray, points: np.ndarray, radius: float = 3.0) -> np.ndarray:
    """How many separate arcs of the mask (probability above one half) a circle of ``radius``
    cells around each point (K, 2) of one image's mask (H, W) crosses: 1 at a rope's end, 2 along
    it or at a kink, more at a crossing."""
    angles = np.linspace(0.0, 2 * np.pi, 32, endpoint=False)
    x = points[:, 0, None] + radius * np.cos(angles)
    y = points[:, 1, None] + radius * np.sin(angles)
    on = bilinear(mask[None], x[None], y[None])[0] > 0.5  # (K, 32)
    return (on & ~np.roll(on, 1, axis=1)).sum(1)


def end_peaks(
    heat: np.ndarray, threshold: float, separation: float, mask: np.ndarray | None = None
) -> list[np.ndarray]:
    """Per image, the end heatmap's peaks (K, 2) as (x, y) cells, strongest first, refined to the
    weighted centre of their 3 x 3 neighbourhood; at least the largest cell. With ``mask``
    (B, H, W), peaks where the mask leaves in one direction only (:func:`mask_branches`) come
    before the others (a kink or a fold can look like an end up close)."""
    batch, height, width = heat.shape
    padded = np.pad(heat, ((0, 0), (1, 1), (1, 1)), constant_values=-1.0)
    neighbours = np.stack(
        [
            padded[:, 1 + dy : 1 + dy + height, 1 + dx : 1 + dx + width]
            for dy in (-1, 0, 1)
            for dx in (-1, 0, 1)
        ]
    )
    local_max = (heat >= neighbours.max(0)) & (heat > threshold)
    out = []
    for b in range(batch):
        ys, xs = np.nonzero(local_max[b])
        if len(xs) == 0:
            flat = int(np.argmax(heat[b]))
            ys, xs = np.array([flat // width]), np.array([flat % width])
        order = np.argsort(-heat[b, ys, xs], kind="stable")
        chosen: list[np.ndarray] = []
        for i in order:
            p = np.array([xs[i], ys[i]], np.float64)
            if all(np.hypot(*(p - q)) >= separation for q in chosen):
                chosen.append(p)
        refined = []
        for p in chosen:
            x, y = int(p[0]), int(p[1])
            y0, y1, x0, x1 = max(y - 1, 0), min(y + 2, height), max(x - 1, 0), min(x + 2, width)
            w = heat[b, y0:y1, x0:x1]
            gy, gx = np.mgrid[y0:y1, x0:x1]
            total = w.sum()
            refined.append(np.array([(w * gx).sum() / total, (w * gy).sum() / total]))
        refined_arr = np.array(refined)
        if mask is not None and len(refined_arr) > 1:
            one_way = mask_branches(mask[b], refined_arr) == 1
            refined_arr = np.concatenate([refined_arr[one_way], refined_arr[~one_way]])
        out.append(refined_arr)
    return out


def _walk(
    mask: np.ndarray,
    heat: np.ndarray,
    direction: np.ndarray,
    place: np.ndarray | None,
    start: np.ndarray,
    heading: np.ndarray,
    targets: list[np.ndarray],
    options: TraceOptions,
    min_length: np.ndarray,
) -> tuple[list[np.ndarray], list[str]]:
    """Walks B walkers from ``start`` (B, 2) along ``heading`` (B,) radians; ``targets`` the end
    peaks each may end at. Returns each walk's points (n, 2) and how it ended."""
    batch = len(start)
    turns = np.radians(np.linspace(-options.max_turn_deg, options.max_turn_deg, options.headings))
    ahead = options.step * np.arange(1, options.lookahead + 1)
    position = start.astype(np.float64).copy()
    angle = heading.astype(np.float64).copy()
    paths = [[p.copy()] for p in position]
    length = np.zeros(batch)
    active = np.ones(batch, bool)
    status = ["length"] * batch
    steps = int(np.ceil(options.max_length / options.step))
    height, width = mask.shape[-2:]
    # Every map the walk reads, one channel each, so that one sampling serves them all; the
    # walk's own cells (VISITED) are written into the same array as it goes.
    fields = np.zeros((batch, height, width, 6))
    fields[..., MASK], fields[..., HEAT] = mask, heat
    fields[..., COS2], fields[..., SIN2] = direction[:, 0], direction[:, 1]
    if place is not None:
        fields[..., PLACE] = place
    free = np.zeros(batch, int)  # steps left without the visited penalty (after a fold)
    if place is not None:
        here = bilinear(place, position[:, 0], position[:, 1])
        rising = here < 0.5
        walked_place = np.where(rising, 0.0, 1.0)
        rate = np.where(rising, 1.0, -1.0) / np.maximum(
            min_length / options.min_length_fraction, 1.0
        )
    offsets = np.linspace(-1.5, 1.5, 7)
    reach = max(options.end_reach, 0.75 * options.step)  # a step must not jump over a peak
    far = options.step * np.arange(options.lookahead + 1, 2 * options.lookahead + 2)
    rows = np.arange(batch)
    for _ in range(steps):
        if not active.any():
            break
        candidates = angle[:, None] + turns[None, :]  # (B, T)
        ux, uy = np.cos(candidates), np.sin(candidates)
        sx = position[:, 0, None, None] + ux[..., None] * ahead
        sy = position[:, 1, None, None] + uy[..., None] * ahead
        seen = sample(fields, sx, sy)  # (B, T, L, 6)
        mask_ahead = seen[..., MASK].mean(-1)  # (B, T)
        first = seen[:, :, 0]
        agreement = first[..., COS2] * np.cos(2 * candidates) + first[..., SIN2] * np.sin(
            2 * candidates
        )
        been = seen[..., VISITED].mean(-1) * (free == 0)[:, None]
        score = (
            mask_ahead
            + options.direction_weight * agreement
            - options.turn_weight * turns**2
            - options.visited_weight * been
        )
        if place is not None:
            last = seen[:, :, -1]
            expected = walked_place[:, None] + rate[:, None] * ahead[-1]
            excess = np.maximum(np.abs(last[..., PLACE] - expected) - options.place_tolerance, 0.0)
            score = score - options.place_weight * excess * (last[..., MASK] > 0.5)
        best = np.argmax(score, 1)
        folding = active & (length < min_length)
        at = sample(fields, position[:, 0], position[:, 1])  # (B, 6)
        folding &= at[:, HEAT] < options.end_threshold
        candidates, best, mask_ahead, folded = _sharp_turns(
            fields, position, angle, candidates, best, mask_ahead, active, folding, options
        )
        free = np.where(folded, options.fold_free_steps, np.maximum(free - 1, 0))
        stopped = active & (mask_ahead[rows, best] < options.stop_probability)
        for b in np.nonzero(stopped)[0]:
            status[b] = "mask"
        active &= ~stopped
        angle = np.where(active, candidates[rows, best], angle)
        new = position + options.step * np.stack([np.cos(angle), np.sin(angle)], -1)
        normal = np.stack([-np.sin(angle), np.cos(angle)], -1)
        # One sampling for the new point, the profile across the heading and the mask beyond.
        qx = np.concatenate(
            [
                new[:, 0, None],
                new[:, 0, None] + normal[:, 0, None] * offsets,
                new[:, 0, None] + np.cos(angle)[:, None] * far,
            ],
            1,
        )
        qy = np.concatenate(
            [
                new[:, 1, None],
                new[:, 1, None] + normal[:, 1, None] * offsets,
                new[:, 1, None] + np.sin(angle)[:, None] * far,
            ],
            1,
        )
        got = sample(fields, qx, qy)
        here_new, profile, ahead_mask = got[:, 0], got[:, 1:8, MASK] ** 2, got[:, 8:, MASK]
        # Centre across the heading where the field is clear.
        field_length = np.hypot(here_new[:, COS2], here_new[:, SIN2])
        shift = (profile * offsets).sum(1) / np.maximum(profile.sum(1), 1e-6)
        centre = (field_length > options.centre_min_field) & active
        new = new + np.where(centre, options.centre_gain * shift, 0.0)[:, None] * normal
        # An end peak passed on the way (an end lying against the rope) is not where the walk
        # ends: the mask goes on straight ahead beyond it.
        beyond = ahead_mask.mean(-1) >= options.stop_probability
        for b in np.nonzero(active)[0]:
            step_length = float(np.hypot(*(new[b] - position[b])))
            length[b] += step_length
            paths[b].append(new[b].copy())
            if length[b] >= min_length[b] and len(targets[b]):
                gaps = np.hypot(*(targets[b] - new[b]).T)
                if gaps.min() <= reach and not beyond[b]:
                    paths[b].append(targets[b][int(np.argmin(gaps))].copy())
                    status[b] = "end"
                    active[b] = False
        if place is not None:
            centred = sample(fields, new[:, 0], new[:, 1])
            walked_place = walked_place + rate * options.step
            trust = centre & (centred[:, MASK] > 0.5)
            walked_place = np.where(
                trust,
                walked_place + options.place_smoothing * (centred[:, PLACE] - walked_place),
                walked_place,
            )
        position = np.where(active[:, None], new, position)
        # Mark where the walk was a few steps ago (not where it is: the cells just behind it
        # would weigh on every heading alike).
        for b in np.nonzero(active)[0]:
            if len(paths[b]) > options.visited_delay:
                x, y = np.round(paths[b][-1 - options.visited_delay]).astype(int)
                fields[
                    b,
                    max(y - 1, 0) : min(y + 2, height),
                    max(x - 1, 0) : min(x + 2, width),
                    VISITED,
                ] = 1.0
    return [np.array(p) for p in paths], status


def _sharp_turns(fields, position, angle, candidates, best, mask_ahead, active, folding, options):
    """Where no heading within ``max_turn_deg`` stays on the mask, headings turned further (up to
    ``sharp_turn_deg`` either way) that stay on the mask and off the walk so far: a kink; and
    where none does either but ``folding`` says the walk may fold back, the best heading on the
    mask over the walk's own cells. Returns the candidates, the choice, the mask ahead and
    which walkers folded."""
    rows = np.arange(len(position))
    folded = np.zeros(len(position), bool)
    stuck = active & (mask_ahead[rows, best] < options.stop_probability)
    if not stuck.any():
        return candidates, best, mask_ahead, folded
    wide = np.radians(np.linspace(options.max_turn_deg, options.sharp_turn_deg, options.headings))
    turns = np.concatenate([-wide[::-1], wide])
    ahead = options.step * np.arange(1, options.lookahead + 1)
    index = np.nonzero(stuck)[0]
    sharp = angle[index, None] + turns[None, :]
    sx = position[index, 0, None, None] + np.cos(sharp)[..., None] * ahead
    sy = position[index, 1, None, None] + np.sin(sharp)[..., None] * ahead
    seen = sample(fields[index], sx, sy)
    on_mask = seen[..., MASK].mean(-1)
    been = seen[..., VISITED].mean(-1)
    score = on_mask - options.visited_weight * been - options.turn_weight * turns**2
    choice = np.argmax(score, 1)
    ok = (on_mask[np.arange(len(index)), choice] >= options.stop_probability) & (
        been[np.arange(len(index)), choice] < 0.5
    )
    fold_choice = np.argmax(on_mask, 1)
    candidates, best, mask_ahead = candidates.copy(), best.copy(), mask_ahead.copy()
    for i, b in enumerate(index):
        if ok[i]:
            candidates[b, best[b]] = sharp[i, choice[i]]
            mask_ahead[b, best[b]] = on_mask[i, choice[i]]
        elif folding[b] and on_mask[i, fold_choice[i]] >= options.stop_probability:
            candidates[b, best[b]] = sharp[i, fold_choice[i]]
            mask_ahead[b, best[b]] = on_mask[i, fold_choice[i]]
            folded[b] = True
    return candidates, best, mask_ahead, folded


def _path_length(path: np.ndarray) -> float:
    return float(np.hypot(*np.diff(path, axis=0).T).sum()) if len(path) > 1 else 0.0


def _start_heading(mask: np.ndarray, starts: np.ndarray, radius: float) -> np.ndarray:
    """For walkers at ``starts`` (B, 2): the angle towards the mask's centre within ``radius``."""
    offsets = np.arange(-int(radius), int(radius) + 1, dtype=np.float64)
    gx, gy = np.meshgrid(offsets, offsets)
    inside = np.hypot(gx, gy) <= radius
    gx, gy = gx[inside], gy[inside]
    w = bilinear(mask, starts[:, 0, None] + gx, starts[:, 1, None] + gy)
    cx = (w * gx).sum(1) / np.maximum(w.sum(1), 1e-6)
    cy = (w * gy).sum(1) / np.maximum(w.sum(1), 1e-6)
    return np.arctan2(cy, cx)


def resample(path: np.ndarray, count: int) -> np.ndarray:
    """A polyline (n, 2) -> ``count`` points evenly along its arc length."""
    if len(path) < 2:
        return np.repeat(path[:1], count, 0)
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return np.repeat(path[:1], count, 0)
    target = np.linspace(0.0, s[-1], count)
    return np.stack([np.interp(target, s, path[:, 0]), np.interp(target, s, path[:, 1])], -1)


def trace(
    maps: np.ndarray, options: TraceOptions | None = None, first_end: np.ndarray | None = None
) -> TraceResult:
    """Traces the ropes of trace maps (B, 4 or 5, H, W): mask and end probabilities, direction
    field and, with 5 channels, the place along the rope. ``first_end`` (B, 2) cells: start at the
    end peak nearest it instead of the strongest."""
    options = options or TraceOptions()
    maps = np.asarray(maps, np.float64)
    if maps.ndim != 4 or maps.shape[1] not in (4, 5):
        raise ValueError(f"trace maps have shape {maps.shape}, expected (B, 4 or 5, H, W)")
    mask, heat, direction = maps[:, 0], maps[:, 1], maps[:, 2:4]
    place = maps[:, 4] if maps.shape[1] == 5 else None
    batch = len(maps)
    peaks = end_peaks(heat, options.end_threshold, options.end_separation, mask)
    if first_end is not None:
        for b, p in enumerate(peaks):
            nearest = int(np.argmin(np.hypot(*(p - first_end[b]).T)))
            peaks[b] = np.concatenate([p[nearest : nearest + 1], np.delete(p, nearest, 0)])
    starts = np.stack([p[0] for p in peaks])
    others = [p[1:] for p in peaks]
    heading = _start_heading(mask, starts, options.start_radius)
    estimate = (mask > 0.5).sum((1, 2)) / options.mask_cells_per_length
    min_length = np.maximum(options.min_length, options.min_length_fraction * estimate)
    paths, status = _walk(
        mask, heat, direction, place, starts, heading, others, options, min_length
    )
    # Walks that did not reach another end: walk again from the other end (the peak farthest
    # from where the walk stopped, or where it stopped) and keep the better of the two.
    again = [b for b in range(batch) if status[b] != "end"]
    if again:
        second_starts, second_targets = [], []
        for b in again:
            stop = paths[b][-1]
            if len(others[b]):
                far = others[b][int(np.argmax(np.hypot(*(others[b] - stop).T)))]
                second_starts.append(far)
            else:
                second_starts.append(stop)
            second_targets.append(np.concatenate([starts[b][None], others[b]]))
        second_starts_arr = np.stack(second_starts)
        sub = (mask[again], direction[again])
        heading2 = _start_heading(sub[0], second_starts_arr, options.start_radius)
        paths2, status2 = _walk(
            sub[0],
            heat[again],
            sub[1],
            None if place is None else place[again],
            second_starts_arr,
            heading2,
            second_targets,
            options,
            min_length[again],
        )
        for i, b in enumerate(again):
            first_gap = abs(_path_length(paths[b]) - estimate[b])
            second_gap = abs(_path_length(paths2[i]) - estimate[b])
            better = (status2[i] == "end") or second_gap < first_gap
            if better:
                paths[b], status[b] = paths2[i], status2[i]
    points = np.stack([resample(p, options.points) for p in paths])
    lengths = np.array([_path_length(p) for p in paths])
    return TraceResult(points, status, lengths)


def cells_to_normalized(points: np.ndarray, cells: int) -> np.ndarray:
    """Cell coordinates (x, y) of an n x n map -> normalised image coordinates."""
    return (np.asarray(points) + 0.5) * (2.0 / cells) - 1.0


def normalized_to_cells(points: np.ndarray, cells: int) -> np.ndarray:
    """The inverse of :func:`cells_to_normalized`."""
    return (np.asarray(points, np.float64) + 1.0) * (cells / 2.0) - 0.5


def seeded_walk(
    maps: np.ndarray,
    prior: np.ndarray,
    options: TraceOptions | None = None,
    tolerance: float = 0.15,
    end_reach: float = 3.0,
) -> np.ndarray:
    """The walk of :func:`trace`, started at the end peak nearest the first point of ``prior``
    (B, 65, 2) (cells; a chain from elsewhere, for example the DSNT head's), kept where it ends
    within ``end_reach`` cells of another end peak with a length within ``tolerance`` of the
    mask's estimate, else ``prior`` itself; in ``prior``'s ordering. Returns (B, 65, 2) cells."""
    options = options or TraceOptions()
    maps = np.asarray(maps, np.float64)
    result = trace(maps, options, first_end=prior[:, 0])
    peaks = end_peaks(maps[:, 1], options.end_threshold, options.end_separation, maps[:, 0])
    estimate = (maps[:, 0] > 0.5).sum((1, 2)) / options.mask_cells_per_length
    out = np.array(prior, np.float64, copy=True)
    for b in range(len(maps)):
        walk = result.points[b]
        others = peaks[b][np.hypot(*(peaks[b] - walk[0]).T) > options.end_separation]
        at_end = len(others) > 0 and np.hypot(*(others - walk[-1]).T).min() <= end_reach
        length_ok = abs(result.length_cells[b] / max(estimate[b], 1e-6) - 1.0) <= tolerance
        if at_end and length_ok:
            forward = np.linalg.norm(walk - prior[b], axis=1).mean()
            backward = np.linalg.norm(walk[::-1] - prior[b], axis=1).mean()
            out[b] = walk if forward <= backward else walk[::-1]
    return out


def trace_maps(
    maps: np.ndarray,
    coarse: torch.Tensor | None = None,
    options: TraceOptions | None = None,
    decoder: str = "place",
    prior: torch.Tensor | None = None,
) -> torch.Tensor:
    """Trace maps (B, 5, H, W) -> 65 points (B, 65, 2), normalised, float32, by ``decoder``
    ("place": :func:`decode_by_place`, "walk": :func:`trace`, "seeded": :func:`seeded_walk`
    from the chain ``prior`` (B, 65, 2), normalised); with a chain ``coarse`` (B, n, 2) near the
    rope, each in the ordering that fits it."""
    cells_per_map = maps.shape[-1]
    if decoder == "place":
        cells = decode_by_place(maps)
    elif decoder == "walk":
        cells = trace(maps, options).points
    elif decoder == "seeded":
        if prior is None:
            raise ValueError("trace decoder 'seeded' needs a prior chain")
        cells = seeded_walk(maps, normalized_to_cells(prior.numpy(), cells_per_map), options)
    else:
        raise ValueError(f"trace decoder is {decoder!r}, expected 'place', 'walk' or 'seeded'")
    points = torch.from_numpy(cells_to_normalized(cells, cells_per_map)).float()
    if coarse is not None:
        seed = coarse.to(points)
        if seed.shape[1] != points.shape[1]:
            seed = interpolate_chain(seed, points.shape[1])
        points = orient_like(seed, points)
    return points


def decode_by_place(
    maps: np.ndarray,
    count: int = 65,
    sigma: float = 0.01,
    threshold: float = 0.5,
    respace: bool = False,
) -> np.ndarray:
    """The chain read from the place channel alone (B, count, 2), in cells: point k is the
    weighted centre of the mask's cells (probability above ``threshold``) whose place lies near
    k / (count - 1), with weights mask * |direction|^2 * exp(-d^2 / (2 sigma^2)) for a place
    distance d (the direction field is short where strands cross, and there the place is a blend
    of the strands' places, so it counts less). No walk:
    nothing to lose at crossings, hairpins or touching ends, as long as the place is right.
    ``respace``: read twice as many points and resample them evenly along their own arc length,
    so that a place that runs faster in one part of the rope than in another does not bunch the
    points (the true points lie evenly along the rope)."""
    if respace:
        dense = decode_by_place(maps, 2 * count - 1, sigma, threshold)
        return np.stack([resample(chain, count) for chain in dense])
    maps = np.asarray(maps, np.float64)
    if maps.ndim != 4 or maps.shape[1] != 5:
        raise ValueError(f"trace maps have shape {maps.shape}, expected (B, 5, H, W)")
    batch, _, height, width = maps.shape
    gy, gx = np.mgrid[0:height, 0:width]
    targets = np.linspace(0.0, 1.0, count)
    out = np.zeros((batch, count, 2))
    for b in range(batch):
        on = maps[b, 0] > threshold
        if not on.any():
            on = maps[b, 0] >= maps[b, 0].max()
        s = maps[b, 4][on]
        w = maps[b, 0][on] * (maps[b, 2][on] ** 2 + maps[b, 3][on] ** 2)
        xy = np.stack([gx[on], gy[on]], -1).astype(np.float64)
        weights = w[None, :] * np.exp(-((s[None, :] - targets[:, None]) ** 2) / (2 * sigma**2))
        total = weights.sum(1, keepdims=True)
        empty = total[:, 0] < 1e-9
        out[b] = (weights @ xy) / np.maximum(total, 1e-9)
        if empty.any():  # no cell near that place: interpolate from the neighbours
            good = ~empty
            for axis in range(2):
                out[b, empty, axis] = np.interp(targets[empty], targets[good], out[b, good, axis])
    return out
