"""The dense coarse stage: its targets, the soft-argmax, both ways of reading the trace maps on
synthetic ropes with a known crossing, a loop and ends that nearly touch, the tracking mode's
ordering, the model's loss and a checkpoint round trip."""

import numpy as np
import pytest
import torch

from rope_learning.perception.chains import direction_agnostic_sq
from rope_learning.perception.dense import (
    DenseNet,
    dense_loss,
    soft_argmax,
    trace_targets,
)
from rope_learning.perception.inference import CHECKPOINT_KIND, load_perception_model, predict
from rope_learning.perception.model import perception_config
from rope_learning.perception.trace import (
    cells_to_normalized,
    decode_by_place,
    mask_branches,
    normalized_to_cells,
    resample,
    seeded_walk,
    trace,
    trace_maps,
)
from rope_learning.training.checkpoints import save_checkpoint

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)

CELLS = 112
CELL = 2.0 / CELLS  # a cell's side, normalised


def even(curve: np.ndarray) -> torch.Tensor:
    """A densely sampled curve (n, 2) -> 65 points evenly along it, as a batch of one."""
    return torch.from_numpy(resample(curve, 65)).float()[None]


def alpha() -> torch.Tensor:
    """A prolate trochoid: one loop, crossing itself once at x = 0."""
    theta = np.linspace(-np.pi, np.pi, 2000)
    return even(np.stack([0.1 * theta - 0.25 * np.sin(theta), -0.25 * np.cos(theta)], -1))


def ring(gap: float) -> torch.Tensor:
    """A circle of radius 0.4 open by ``gap`` (normalised) between its ends."""
    theta = np.linspace(0.0, 2 * np.pi - gap / 0.4, 2000)
    return even(np.stack([0.4 * np.cos(theta), 0.4 * np.sin(theta)], -1))


def s_curve() -> torch.Tensor:
    t = np.linspace(-1.0, 1.0, 2000)
    return even(np.stack([0.6 * t, 0.3 * np.sin(3 * t)], -1))


def oracle_maps(points: torch.Tensor) -> np.ndarray:
    """Trace maps (B, 5, 112, 112) drawn from the true chain: what a perfect network outputs."""
    mask, heat, direction, place, _ = trace_targets(points, CELLS, 0.9, 1.5)
    return torch.cat([mask[:, None].float(), heat[:, None], direction, place[:, None]], 1).numpy()


def cell_error(cells: np.ndarray, truth: torch.Tensor) -> tuple[float, float]:
    """The mean point distance in cells of a chain in cells, in the better and the worse
    ordering (a right order has the first small and the second large)."""
    points = torch.from_numpy(cells_to_normalized(cells, CELLS)).float()
    forward = ((points - truth).norm(dim=-1).mean() / CELL).item()
    backward = ((points - truth.flip(1)).norm(dim=-1).mean() / CELL).item()
    return min(forward, backward), max(forward, backward)


def test_soft_argmax_returns_a_known_peak():
    logits = torch.full((1, 2, 56, 56), -50.0)
    logits[0, 0, 10, 40] = 50.0  # row 10, column 40
    logits[0, 1, 30, 5] = 50.0
    points = soft_argmax(logits)[0]
    expected = torch.tensor(
        [[(40.5) * 2 / 56 - 1, 10.5 * 2 / 56 - 1], [5.5 * 2 / 56 - 1, 30.5 * 2 / 56 - 1]]
    )
    torch.testing.assert_close(points, expected, atol=1e-5, rtol=0)
    # Two equal peaks: their midpoint (the expectation, as DSNT reads it).
    logits[0, 0, 10, 20] = 50.0
    torch.testing.assert_close(soft_argmax(logits)[0, 0, 0], torch.tensor(30.5 * 2 / 56 - 1))


def test_targets_of_a_straight_rope():
    line = even(np.stack([np.linspace(-0.5, 0.5, 100), np.full(100, 0.0905)], -1))
    mask, heat, direction, place, single = trace_targets(line, CELLS, 0.9, 1.5)
    on = mask[0]
    rows = torch.nonzero(on.any(1))[:, 0]
    assert 1 <= len(rows) <= 2  # a rope along a row of cells
    length_cells = 1.0 / CELL
    assert abs(on.sum().item() / len(rows) - length_cells) <= 3
    torch.testing.assert_close(
        direction[0, :, on], torch.tensor([[1.0], [0.0]]).expand(2, int(on.sum()))
    )
    row = int(rows[0])
    values = place[0, row][on[row]]
    assert torch.all(values[1:] > values[:-1])  # 0 at the first point's end, rising
    assert single[0][on].all()
    for x in (-0.5, 0.5):  # the heatmap's peaks at the ends, nothing in the middle
        column = int(round((x + 1) / CELL - 0.5))
        assert heat[0, row, column] > 0.7
    assert heat[0, row, CELLS // 2] < 1e-3


def test_direction_target_is_short_where_strands_cross():
    mask, _, direction, _, single = trace_targets(alpha(), CELLS, 0.9, 1.5)
    crossing_row = int(round((0.25 * np.cos(np.pi - 2.1) + 1) / CELL - 0.5))
    centre = CELLS // 2  # x = 0
    length = direction[0, :, crossing_row - 1 : crossing_row + 2, centre - 1 : centre + 1].norm(
        dim=0
    )
    assert length.min() < 0.6
    assert not single[0, crossing_row - 1 : crossing_row + 2, centre - 1 : centre + 1].all()


@pytest.mark.parametrize("name", ["s_curve", "alpha", "ring_nearly_closed"])
def test_both_decoders_follow_synthetic_ropes_in_order(name):
    truth = {"s_curve": s_curve, "alpha": alpha, "ring_nearly_closed": lambda: ring(3 * CELL)}[
        name
    ]()
    maps = oracle_maps(truth)
    for cells in (decode_by_place(maps)[0], trace(maps).points[0]):
        better, worse = cell_error(cells, truth)
        assert better < 0.8, (name, better)  # under a cell (9 mm at 1 m per image)
        assert worse > 5 * better
    result = trace(maps)
    assert result.status == ["end"]
    assert abs(result.length_cells[0] - 64 * (truth[0, 1] - truth[0, 0]).norm().item() / CELL) < 4


def test_walk_without_the_place_goes_straight_through_the_crossing():
    truth = alpha()
    better, _ = cell_error(trace(oracle_maps(truth)[:, :4]).points[0], truth)
    assert better < 0.8


def test_tracking_mode_keeps_the_given_ordering():
    truth = s_curve()
    maps = oracle_maps(truth)
    for decoder in ("place", "walk"):
        forward = trace_maps(maps, truth, decoder=decoder)
        backward = trace_maps(maps, truth.flip(1), decoder=decoder)
        assert (forward - truth).norm(dim=-1).mean() < CELL
        assert (backward - truth.flip(1)).norm(dim=-1).mean() < CELL


def test_seeded_walk_keeps_the_prior_ordering_and_falls_back_to_it():
    truth = alpha()
    maps = oracle_maps(truth)
    prior = normalized_to_cells(truth.flip(1).numpy(), CELLS)
    walked = seeded_walk(maps, prior)
    assert np.linalg.norm(walked - prior, axis=-1).mean() < 0.8  # the prior's ordering
    # A prior far off the mask's ends (a walk that cannot agree with the mask's length): the
    # walk is kept only where it is plausible, and here a mask cut in half is not.
    cut = maps.copy()
    cut[:, 0, :, : CELLS // 2] = 0.0
    np.testing.assert_allclose(seeded_walk(cut, prior), prior)


def test_mask_branches_tells_ends_from_the_middle():
    mask = oracle_maps(s_curve())[0, 0]
    cells = normalized_to_cells(s_curve()[0].numpy(), CELLS)
    branches = mask_branches(mask, cells[[0, 32, 64]])
    assert branches.tolist() == [1, 2, 1]


def test_bad_maps_are_refused_by_name():
    with pytest.raises(ValueError, match=r"\(B, 4 or 5, H, W\)"):
        trace(np.zeros((1, 3, 8, 8)))
    with pytest.raises(ValueError, match=r"\(B, 5, H, W\)"):
        decode_by_place(np.zeros((1, 4, 8, 8)))
    with pytest.raises(ValueError, match="'spiral'"):
        trace_maps(oracle_maps(s_curve()), decoder="spiral")
    with pytest.raises(ValueError, match="'zigzag'"):
        DenseNet(perception_config("dense", "cpu", dense_head="zigzag"))
    with pytest.raises(ValueError, match="needs dense_head 'both'"):
        DenseNet(perception_config("dense", "cpu", trace_decoder="seeded"))


@pytest.mark.parametrize(
    ("head", "decoder"),
    [("trace", "place"), ("trace", "walk"), ("dsnt", "place"), ("both", "seeded")],
)
def test_dense_model_learns_and_round_trips(head, decoder, tmp_path):
    torch.manual_seed(0)
    config = perception_config(
        "dense", "cpu", dense_head=head, trace_decoder=decoder, widths=[4, 4, 8, 8, 8]
    )
    model = DenseNet(config)
    images = torch.randn(2, 3, 224, 224)
    truth = torch.cat([s_curve(), alpha()])
    optimizer = torch.optim.Adam(model.parameters(), 1e-2)
    losses = []
    for _ in range(15):
        loss = dense_loss(model, model.maps(images), truth)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(loss.item())
    assert losses[-1] < 0.7 * losses[0]
    model.eval()
    path = tmp_path / "dense.pt"
    save_checkpoint(path, CHECKPOINT_KIND, config, model, {"rms_m": 0.1})
    loaded, payload = load_perception_model(path)
    assert payload["config"]["dense_head"] == head
    assert payload["config"]["trace_decoder"] == decoder
    uint8 = torch.randint(0, 255, (2, 224, 224, 3), dtype=torch.uint8)
    torch.testing.assert_close(predict(loaded, uint8), predict(model, uint8))
    assert predict(loaded, uint8).shape == (2, 65, 2)
    assert predict(loaded, uint8, symmetries=8).shape == (2, 65, 2)
    assert torch.isfinite(direction_agnostic_sq(predict(loaded, uint8), truth)).all()
