"""The perception network's parts: spatial-transformer crops, region coordinates, the segment
merging, the losses and metrics, checkpoints and backbone weights."""

import math

import numpy as np
import pytest
import torch

from rope_learning.perception.chains import (
    direction_agnostic_distance,
    direction_agnostic_sq,
    interpolate_chain,
    subsample,
)
from rope_learning.perception.losses import (
    POINT_LOSSES,
    aux_loss,
    dense_targets,
    levels_loss,
    perturbed_coarse,
)
from rope_learning.perception.metrics import (
    curve_errors_m,
    metrics_by_crossings,
    perception_metrics,
    self_crossings,
)
from rope_learning.perception.model import (
    PerceptionNet,
    crop_regions,
    image_to_region,
    merge_segments,
    perception_config,
    region_frames,
    region_to_image,
)

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

TINY = {
    "widths": [4, 4, 4, 4, 4],
    "coarse_hidden": [16],
    "refine_hidden": [8],
    "direct_hidden": [16],
}


def test_crop_of_a_linear_feature_map_returns_its_values_at_the_region_points():
    # A feature map whose value is a known linear function of the normalised coordinates: channel
    # 0 = x, channel 1 = y (align_corners=False pixel centres), channel 2 = 2x - y + 0.5.
    h, w = 40, 48
    xs = (torch.arange(w, dtype=torch.float64) * 2 + 1) / w - 1
    ys = (torch.arange(h, dtype=torch.float64) * 2 + 1) / h - 1
    fx, fy = xs[None, :].expand(h, w), ys[:, None].expand(h, w)
    features = torch.stack([fx, fy, 2 * fx - fy + 0.5])[None].double()
    centre = torch.tensor([[[0.1, -0.2], [-0.3, 0.25]]], dtype=torch.float64)
    half = torch.tensor([[0.3, 0.2]], dtype=torch.float64)
    angle = torch.tensor([[0.4, -2.0]], dtype=torch.float64)
    axis = torch.stack([angle.cos(), angle.sin()], -1)
    crops = crop_regions(features, centre, half, axis)  # (1, 2, 3, 7, 7)
    assert crops.shape == (1, 2, 3, 7, 7)
    a = (torch.arange(7, dtype=torch.float64) * 2 + 1) / 7 - 1  # crop cell centres
    grid = torch.stack([a[None, :].expand(7, 7), a[:, None].expand(7, 7)], -1).reshape(1, 1, 49, 2)
    expected = region_to_image(grid.expand(1, 2, 49, 2), centre, half, axis)  # (1, 2, 49, 2)
    got = crops.reshape(1, 2, 3, 49).permute(0, 1, 3, 2)
    torch.testing.assert_close(got[..., 0], expected[..., 0], atol=1e-9, rtol=0)
    torch.testing.assert_close(got[..., 1], expected[..., 1], atol=1e-9, rtol=0)
    torch.testing.assert_close(
        got[..., 2], 2 * expected[..., 0] - expected[..., 1] + 0.5, atol=1e-9, rtol=0
    )


def test_region_and_image_coordinates_invert_each_other():
    g = torch.Generator().manual_seed(3)
    chain = torch.rand(4, 9, 2, generator=g, dtype=torch.float64) * 1.6 - 0.8
    centre, half, axis = region_frames(chain, 2.5, 0.12)
    local = torch.rand(4, 8, 5, 2, generator=g, dtype=torch.float64) * 2 - 1
    image = region_to_image(local, centre, half, axis)
    torch.testing.assert_close(image_to_region(image, centre, half, axis), local)
    # A segment's own end points sit at (-+L / side, 0) of its region (half side = 1);
    # side = max(2.5 L, 0.12).
    ends = image_to_region(torch.stack([chain[:, :-1], chain[:, 1:]], 2), centre, half, axis)
    length = (chain[:, 1:] - chain[:, :-1]).norm(dim=-1)
    torch.testing.assert_close(ends[..., 1], torch.zeros_like(ends[..., 1]), atol=1e-12, rtol=0)
    torch.testing.assert_close(ends[:, :, 1, 0], 0.5 * length / half, atol=1e-12, rtol=0)
    torch.testing.assert_close(half, 0.5 * torch.clamp(2.5 * length, min=0.12))


def test_merging_doubles_the_segments_exactly():
    # Segment k runs from point k to k + 1 of a chain with 8 segments; starts and ends disagree
    # by known offsets, which the merge averages; middles are kept.
    g = torch.Generator().manual_seed(0)
    points = torch.rand(2, 9, 2, generator=g, dtype=torch.float64)
    jitter = torch.rand(2, 8, 2, generator=g, dtype=torch.float64) * 0.01
    start = points[:, :-1] + jitter
    end = points[:, 1:] - jitter
    middle = 0.5 * (points[:, :-1] + points[:, 1:]) + 0.003
    merged = merge_segments(start, middle, end)
    assert merged.shape == (2, 17, 2)
    torch.testing.assert_close(merged[:, 0], start[:, 0])
    torch.testing.assert_close(merged[:, -1], end[:, -1])
    torch.testing.assert_close(merged[:, 1::2], middle)
    torch.testing.assert_close(merged[:, 2:-1:2], 0.5 * (end[:, :-1] + start[:, 1:]))
    # 9 -> 17 -> 33 -> 65 with exact subdivision gives the evenly subdivided chain.
    line = torch.linspace(0, 1, 9, dtype=torch.float64)[None, :, None].expand(1, 9, 2).clone()
    for count in (17, 33, 65):
        line = merge_segments(line[:, :-1], 0.5 * (line[:, :-1] + line[:, 1:]), line[:, 1:])
        assert line.shape[1] == count
    torch.testing.assert_close(line[0, :, 0], torch.linspace(0, 1, 65, dtype=torch.float64))


def test_untrained_refinement_is_the_midpoint_subdivision_of_the_coarse_chain():
    model = PerceptionNet(perception_config("coarse_to_fine", "cpu", **TINY)).eval()
    coarse = torch.stack([torch.linspace(-0.5, 0.5, 9), 0.2 * torch.linspace(-1, 1, 9) ** 2], -1)[
        None
    ]
    levels = model.levels(torch.randn(1, 3, 224, 224), coarse)
    assert [lv.shape[1] for lv in levels] == [9, 17, 33, 65]
    torch.testing.assert_close(subsample(levels[-1], 9), coarse, atol=1e-6, rtol=0)
    torch.testing.assert_close(
        levels[-1][:, 1], 0.125 * coarse[:, 1] + 0.875 * coarse[:, 0], atol=1e-6, rtol=0
    )


def test_levels_from_features_are_the_levels_of_the_image():
    model = PerceptionNet(perception_config("coarse_to_fine", "cpu", **TINY)).eval()
    image = torch.randn(2, 3, 224, 224)
    coarse = 0.3 * torch.randn(2, 9, 2)
    for start in (None, coarse):
        direct = model.levels(image, start)
        shared = model.levels_from_features(*model.backbone(image), start)
        for a, b in zip(direct, shared, strict=True):
            torch.testing.assert_close(a, b)


def test_further_refinement_passes_start_from_the_last_chain():
    model = PerceptionNet(perception_config("coarse_to_fine", "cpu", **TINY)).eval()
    image = torch.randn(1, 3, 224, 224)
    coarse = torch.stack([torch.linspace(-0.5, 0.5, 9), 0.2 * torch.linspace(-1, 1, 9) ** 2], -1)
    # Untrained heads subdivide: a second pass from the 9 points of the first changes nothing.
    once = model(image, coarse[None])
    torch.testing.assert_close(model(image, coarse[None], passes=2), once, atol=1e-6, rtol=0)
    with torch.no_grad():
        model.refine_heads[0][-1].bias.fill_(0.05)  # now each pass moves the points
    with torch.no_grad():
        once = model(image, coarse[None])
        twice = model(image, coarse[None], passes=2)
        again = model(image, subsample(once, 9))
    torch.testing.assert_close(twice, again, atol=1e-6, rtol=0)
    assert float((twice - once).abs().max()) > 1e-3
    with pytest.raises(ValueError, match="passes is 0"):
        model(image, passes=0)


def test_perturbed_coarse_moves_the_true_chain_by_the_asked_error():
    truth = torch.stack([torch.linspace(-0.6, 0.6, 65), torch.zeros(65)], -1).expand(4000, -1, -1)
    exact = perturbed_coarse(truth, 0.0, torch.Generator().manual_seed(0))
    torch.testing.assert_close(exact, subsample(truth, 9), atol=0, rtol=0)
    moved = perturbed_coarse(truth, 0.1, torch.Generator().manual_seed(0)) - subsample(truth, 9)
    # Per coordinate: scale^2 (shift^2 + jitter^2) / 2 with scale ~ U(0, 0.1): variance 0.1^2 / 3.
    per_coordinate = float(moved.pow(2).mean().sqrt())
    assert per_coordinate == pytest.approx(0.1 / math.sqrt(3), rel=0.05)
    # Half of it is one shift per chain: the points of a chain move together.
    common = moved - moved.mean(1, keepdim=True)
    assert float(common.pow(2).mean()) == pytest.approx(0.5 * per_coordinate**2 * 8 / 9, rel=0.1)
    again = perturbed_coarse(truth, 0.1, torch.Generator().manual_seed(0)) - subsample(truth, 9)
    torch.testing.assert_close(moved, again, atol=0, rtol=0)


# The distance loss's 1e-12 under the square root leaves 1e-6 on a point on its target.
@pytest.mark.parametrize(("point_loss", "zero"), [("squared", 0.0), ("distance", 1e-6)])
def test_direction_agnostic_loss_is_symmetric_and_zero_for_either_ordering(point_loss, zero):
    per_sample = POINT_LOSSES[point_loss]
    g = torch.Generator().manual_seed(1)
    truth = torch.rand(3, 65, 2, generator=g)
    predicted = truth + 0.01 * torch.randn(3, 65, 2, generator=g)
    a = per_sample(predicted, truth)
    torch.testing.assert_close(a, per_sample(predicted, truth.flip(1)))
    torch.testing.assert_close(a, per_sample(predicted.flip(1), truth))
    assert float(per_sample(truth.flip(1), truth).max()) <= zero
    levels = [subsample(predicted, n) for n in (9, 17, 33, 65)]
    torch.testing.assert_close(
        levels_loss(levels, truth, point_loss=point_loss),
        levels_loss(levels, truth.flip(1), point_loss=point_loss),
    )
    m1 = perception_metrics(truth.flip(1), truth, 1.0)
    assert m1["rms_m"] == 0.0 and m1["max_dev_m"] == 0.0
    # A known error: every point 1 cm off in a 1 m workspace (0.02 normalised units).
    shifted = perception_metrics(truth + torch.tensor([0.02, 0.0]), truth, 1.0)
    assert math.isclose(shifted["rms_m"], 0.01, rel_tol=1e-4)
    assert math.isclose(shifted["mean_dev_m"], 0.01, rel_tol=1e-4)


def wave(u: torch.Tensor) -> torch.Tensor:
    """Points of one curve, y = 0.3 sin(3x), at the parameters u (x) in [-0.5, 0.5]."""
    return torch.stack([u, 0.3 * torch.sin(3 * u)], -1)[None]


def test_self_crossings_count_where_a_chain_crosses_itself():
    s = torch.linspace(0.0, 1.0, 65)
    straight = torch.stack([s - 0.5, 0.2 * s], -1)
    # The letter alpha: the chain turns back and crosses its first stretch once; a zigzag
    # across it crosses twice (neither crossing where the chain has a point: one there would
    # count more than once).
    one_loop = interpolate_chain(
        torch.tensor([[[-0.5, 0.0], [0.3, 0.0], [0.3, 0.3], [0.013, 0.3], [0.013, -0.29]]]), 65
    )[0]
    two_loops = interpolate_chain(
        torch.tensor([[[-0.5, 0.0], [0.47, 0.0], [0.4, 0.3], [0.3, -0.25], [0.2, 0.35]]]), 65
    )[0]
    # A hairpin whose strands run 0.01 apart and never meet: no crossing.
    hairpin = torch.cat([straight[:33], straight[32:].flip(0)[1:] + torch.tensor([0.0, 0.01])])
    chains = torch.stack([straight, one_loop, two_loops, hairpin])
    assert self_crossings(chains).tolist() == [0, 1, 2, 0]
    assert self_crossings(chains, chunk=3).tolist() == [0, 1, 2, 0]  # in chunks of 3 and 1
    assert self_crossings(torch.stack([one_loop.flip(0)])).tolist() == [1]  # either ordering

    errors = torch.tensor([[0.01] * 65, [0.03] * 65, [0.05] * 65])
    truth = torch.stack([straight, one_loop, straight])
    groups = metrics_by_crossings(errors, truth)
    assert [(g["crossings"], g["images"]) for g in groups] == [("0", 2), ("1", 1)]
    assert groups[0]["rms_m"] == pytest.approx(math.sqrt((0.01**2 + 0.05**2) / 2))
    assert groups[1]["rms_m"] == pytest.approx(0.03)


def test_curve_errors_ignore_where_along_the_rope_the_points_lie():
    truth = wave(torch.linspace(-0.5, 0.5, 65))
    same = curve_errors_m(truth.flip(1), truth, 1.0)
    assert float(same["off_rope_m"]) < 1e-6 and float(same["missed_m"]) < 1e-6
    assert math.isclose(float(same["length_ratio"]), 1.0, rel_tol=1e-6)
    # The same curve with its points bunched towards one end: 6 cm of point RMS, no curve error.
    slid = wave(torch.linspace(0, 1, 65) ** 1.5 - 0.5)
    assert perception_metrics(slid, truth, 1.0)["rms_m"] > 0.05
    errors = curve_errors_m(slid, truth, 1.0)
    assert float(errors["off_rope_m"]) < 1e-4 and float(errors["missed_m"]) < 1e-4
    # Half the rope: on it, but a quarter of its length (in the mean) away from the other half.
    half = curve_errors_m(wave(torch.linspace(-0.5, 0.0, 65)), truth, 1.0)
    assert float(half["off_rope_m"]) < 1e-4
    assert 0.05 < float(half["missed_m"]) < 0.15
    assert math.isclose(float(half["length_ratio"]), 0.5, rel_tol=1e-3)
    # A straight rope and a chain 2 cm beside it (0.02 normalised units in a 2 m workspace), per
    # image of a batch.
    straight = wave(torch.linspace(-0.5, 0.5, 65)) * torch.tensor([1.0, 0.0])
    batch = torch.cat([straight, straight + torch.tensor([0.0, 0.02])])
    beside = curve_errors_m(batch, torch.cat([straight, straight]), 2.0, chunk=1)
    torch.testing.assert_close(beside["off_rope_m"], torch.tensor([0.0, 0.02]), atol=1e-6, rtol=0.0)
    with pytest.raises(ValueError, match=r"\(1, 65, 2\) and \(1, 33, 2\)"):
        curve_errors_m(truth, subsample(truth, 33), 1.0)


def test_coarse_loss_weight_is_a_weighted_mean_of_the_levels():
    g = torch.Generator().manual_seed(2)
    truth = torch.rand(4, 65, 2, generator=g)
    levels = [subsample(truth, n) + 0.01 * n for n in (9, 17, 33, 65)]
    each = [float(direction_agnostic_sq(lv, subsample(truth, lv.shape[1])).mean()) for lv in levels]
    assert math.isclose(float(levels_loss(levels, truth)), np.mean(each), rel_tol=1e-6)
    weighted = float(levels_loss(levels, truth, coarse_weight=4.0))
    assert math.isclose(weighted, (4 * each[0] + sum(each[1:])) / 7, rel_tol=1e-6)


def test_distance_loss_is_the_mean_point_distance():
    g = torch.Generator().manual_seed(3)
    truth = torch.rand(3, 65, 2, generator=g)
    # Every point moved by (0.03, 0.04): a distance of 0.05 each.
    moved = direction_agnostic_distance(truth + torch.tensor([0.03, 0.04]), truth)
    torch.testing.assert_close(moved, torch.full((3,), 0.05), rtol=1e-5, atol=1e-6)
    levels = [subsample(truth, n) for n in (9, 17, 33, 65)]
    exact = truth.clone().requires_grad_()
    levels_loss([exact], truth, point_loss="distance").backward()
    assert torch.isfinite(exact.grad).all()
    with pytest.raises(ValueError, match="point_loss is 'huber'"):
        levels_loss(levels, truth, point_loss="huber")


def test_dense_targets_of_a_straight_rope():
    # A rope along y = 0.05 from x = -0.8 to 0.8 on a 20 x 20 grid (cells 0.1 wide, centres at
    # -0.95, -0.85, ...): only row 10 (centre y = 0.05) is within half a cell side.
    x = torch.linspace(-0.8, 0.8, 65)
    rope = torch.stack([x, torch.full_like(x, 0.05)], -1)[None]
    inside, place = dense_targets(rope, 20, 20)
    assert inside.shape == (1, 20, 20)
    assert inside[0].nonzero()[:, 0].unique().tolist() == [10]
    assert inside[0, 10].nonzero()[:, 0].tolist() == list(range(2, 18))
    # Cell centre x = 0.05 is 0.05 / 0.8 of the half length from the middle.
    assert float(place[0, 10, 10]) == pytest.approx(0.05 / 0.8, abs=1e-5)
    assert float(place[0, 10, 17]) == pytest.approx(0.75 / 0.8, abs=1e-5)
    flipped_inside, flipped_place = dense_targets(rope.flip(1), 20, 20)
    assert torch.equal(flipped_inside, inside)
    torch.testing.assert_close(flipped_place, place, atol=1e-5, rtol=0)
    # Maps that say exactly that (large logits, the place's logit) have a loss near zero; the
    # loss falls towards them from zero maps.
    logit = torch.logit(place.clamp(1e-4, 1 - 1e-4))
    exact = torch.stack([20.0 * (2 * inside.float() - 1), logit], 1)
    assert float(aux_loss(exact, rope)) < 1e-3
    assert float(aux_loss(torch.zeros_like(exact), rope)) > 0.5


@pytest.mark.parametrize("kind", ["coarse_to_fine", "direct"])
def test_head_pool_sets_the_grid_the_heads_see(kind):
    # Without the strided stem block 5 is 14 x 14 at 224 x 224: head_pool 14 leaves it unpooled.
    unstrided = dict(TINY, stem_stride=1)
    model = PerceptionNet(perception_config(kind, "cpu", head_pool=14, **unstrided)).eval()
    features, pooled = model.backbone(torch.randn(2, 3, 224, 224))
    assert pooled.shape == (2, 4, 14, 14) and features[4].shape[-1] == 14
    assert torch.equal(pooled, features[4])
    assert model(torch.randn(2, 3, 224, 224)).shape == (2, 65, 2)
    # The cpu preset's stem halves the image first: its block 5 is 7 x 7, and a larger head_pool
    # would only repeat its values.
    strided = PerceptionNet(perception_config(kind, "cpu", head_pool=14, **TINY)).eval()
    with pytest.raises(ValueError, match=r"head_pool 14 is larger than block 5's 7 x 7"):
        strided(torch.randn(1, 3, 224, 224))
