"""The perception data's transforms: the 8 symmetries of the square and their inverses, the
symmetric median, shard splits, image fitting, and the appearance augmentation."""

import numpy as np
import pytest
import torch

from rope_learning.perception.data import (
    appearance_batch,
    augment_batch,
    dihedral,
    draw_arm,
    hsv_to_rgb,
    split_by_file,
    table_and_rope_colours,
    undo_dihedral,
)
from rope_learning.perception.inference import (
    fit_image,
    predict,
    symmetric_median,
)

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


@pytest.mark.parametrize("op", range(8))
def test_dihedral_augmentation_moves_the_points_with_the_image(op):
    # A dot drawn at each of three points must be found where the transformed points say.
    points = torch.tensor([[[-0.6, -0.3], [0.2, 0.5], [0.7, -0.8]]])
    image = torch.zeros(1, 224, 224, 3, dtype=torch.uint8)
    for x, y in points[0]:
        u, v = round((float(x) + 1) * 112 - 0.5), round((float(y) + 1) * 112 - 0.5)
        image[0, v, u] = 255
    out_image, out_points = dihedral(image, points, op)
    for x, y in out_points[0]:
        u, v = ((x + 1) * 224 - 1) / 2, ((y + 1) * 224 - 1) / 2
        window = out_image[0, int(v) - 1 : int(v) + 3, int(u) - 1 : int(u) + 3, 0]
        assert window.max() == 255, (op, float(x), float(y))
    assert int(out_image.sum()) == int(image.sum())
    generator = torch.Generator().manual_seed(op)
    batch_images, batch_points = augment_batch(
        image.expand(4, -1, -1, -1), points.expand(4, -1, -1), generator
    )
    assert batch_images.shape == (4, 224, 224, 3) and batch_points.shape == (4, 3, 2)


@pytest.mark.parametrize("op", range(8))
def test_undo_dihedral_maps_points_back(op):
    points = torch.rand(3, 65, 2, generator=torch.Generator().manual_seed(op)) * 2 - 1
    image = torch.zeros(3, 8, 8, 3, dtype=torch.uint8)
    assert torch.equal(undo_dihedral(dihedral(image, points, op)[1], op), points)


def test_eight_symmetries_of_an_equivariant_network_agree_with_one():
    image = torch.zeros(2, 224, 224, 3, dtype=torch.uint8)
    image[0, 30:40, 150:170, 0] = 255  # red blob upper right
    image[0, 180:190, 20:30, 1] = 255  # green blob lower left
    image[1, 100:110, 60:64, 0] = 255
    image[1, 10:14, 200:220, 1] = 255
    model = TwoBlobChain()
    once = predict(model, image)
    assert once[0, 0, 0] > 0.2 and once[0, 0, 1] < -0.5  # red end upper right, as drawn
    eight = predict(model, image, symmetries=8)
    assert torch.allclose(eight, once, atol=1e-5)
    seed = once[:, ::8].clone()
    model.seeds.clear()
    predict(model, image, coarse=seed, symmetries=8)
    # Each pass got the seed transformed with its image: mapped back, it is the seed again.
    assert all(torch.allclose(undo_dihedral(s, op), seed) for op, s in enumerate(model.seeds))
    with pytest.raises(ValueError, match="symmetries is 4, expected one of"):
        predict(model, image, symmetries=4)


def test_symmetric_median_takes_the_middle_and_ignores_the_ordering():
    chain = torch.linspace(-0.5, 0.5, 65)[:, None].repeat(1, 2)[None]  # (1, 65, 2)
    offsets = torch.tensor([-0.3, -0.02, -0.01, 0.0, 0.02, 0.03, 0.04, 0.5])
    chains = torch.stack([chain + d for d in offsets])
    chains[1::2] = chains[1::2].flip(2)  # half of them read from the other end
    median = symmetric_median(chains)  # in the first chain's ordering
    assert torch.allclose(median, chain + 0.01, atol=1e-6)  # mean of the 4th and 5th: 0.0, 0.02


def test_split_by_file_keeps_whole_shards_for_validation():
    train, val = split_by_file(2500, 1000, 1)
    assert train.tolist() == list(range(2000)) and val.tolist() == list(range(2000, 2500))
    with pytest.raises(ValueError, match="validation_shards is 3"):
        split_by_file(2500, 1000, 3)


def test_fit_image_pads_to_a_square_and_maps_points_back():
    image = np.zeros((300, 500, 3), np.uint8)
    image[140:160, 390:410] = 255  # a square around (400, 150)
    fitted, fit = fit_image(image)
    assert fitted.shape == (224, 224, 3)
    assert (fit.side_px, fit.left_px, fit.top_px) == (500, 0, 100)
    ys, xs = np.nonzero(fitted[..., 0] > 127)
    centre224 = np.array([xs.mean(), ys.mean()])
    np.testing.assert_allclose(fit.to_input(centre224), [399.5, 149.5], atol=1.5)
    uv = np.array([[12.3, 250.0], [499.0, 0.0]])
    np.testing.assert_allclose(fit.to_input(fit.to_network(uv)), uv)
    with pytest.raises(ValueError, match="image has shape"):
        fit_image(np.zeros((10, 10), np.uint8))


def test_appearance_batch_is_seeded_and_keeps_the_image_format():
    images = torch.full((4, 224, 224, 3), 250, dtype=torch.uint8)
    images[:, 100:104, 40:180] = torch.tensor([220, 30, 30], dtype=torch.uint8)  # a red rope
    first = appearance_batch(images, torch.Generator().manual_seed(5))
    again = appearance_batch(images, torch.Generator().manual_seed(5))
    other = appearance_batch(images, torch.Generator().manual_seed(6))
    assert first.dtype == torch.uint8 and first.shape == images.shape
    assert torch.equal(first, again)
    assert not torch.equal(first, other)


def test_arm_ends_on_the_rope_seven_times_in_ten_over_its_shadow():
    rng = np.random.default_rng(0)
    on_rope = shadowed = 0
    draws = 200
    for _ in range(draws):
        image = np.full((224, 224, 3), 100, np.uint8)
        draw_arm(image, np.array([[112, 112]]), rng)
        on_rope += int(image[112, 112].min() > 180)  # the capsule covers the rope's pixel
        shadowed += int((image.max(-1) < 95).any())  # darker than the table somewhere
    assert 0.6 < on_rope / draws < 0.85
    assert shadowed > 0.9 * draws


def test_hsv_to_rgb_matches_colorsys():
    import colorsys

    hsv = torch.rand(50, 3, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    expected = torch.tensor([colorsys.hsv_to_rgb(*c) for c in hsv.tolist()], dtype=torch.float64)
    assert torch.allclose(hsv_to_rgb(hsv), expected, atol=1e-12)


def test_rope_colours_stand_out_from_the_table():
    table, rope = table_and_rope_colours(500, torch.Generator().manual_seed(2))
    assert table.shape == rope.shape == (500, 1, 1, 3)
    distance = (rope - table).norm(dim=-1).flatten()
    assert bool((distance > 90.0 / 255.0).all())
    saturation = 1.0 - table.amin(-1) / table.amax(-1)
    assert float(saturation.max()) <= 0.35 + 1e-6  # tables are greyish, as in the real domain
    dark = table.amax(-1).flatten() < 0.5
    assert 0.2 < float(dark.float().mean()) < 0.4  # three in ten


def test_basic_appearance_draws_no_arm(monkeypatch):
    import rope_learning.perception.data as data

    calls = []
    monkeypatch.setattr(data, "draw_arm", lambda *args: calls.append(args))
    images = torch.full((16, 224, 224, 3), 250, dtype=torch.uint8)
    images[:, 100:104, 40:180] = torch.tensor([220, 30, 30], dtype=torch.uint8)
    data.appearance_batch(images, torch.Generator().manual_seed(0), scene=False)
    assert not calls
    data.appearance_batch(images, torch.Generator().manual_seed(0))
    assert 4 <= len(calls) <= 14  # six in ten of 16


class TwoBlobChain(torch.nn.Module):
    """A stand-in network that commutes with the square's symmetries: 65 points from the centroid
    of the red pixels to that of the green ones (normalised coordinates, align_corners=False)."""

    def __init__(self):
        super().__init__()
        self.unused = torch.nn.Parameter(torch.zeros(1))
        self.seeds = []

    def forward(self, images, seed=None, passes=1):
        self.seeds.append(seed)
        _, _, h, w = images.shape
        xs = (torch.arange(w) * 2 + 1) / w - 1
        ys = (torch.arange(h) * 2 + 1) / h - 1
        grid = torch.stack(torch.meshgrid(xs, ys, indexing="xy"), -1)  # (H, W, 2): x, y

        def centroid(mask):
            weights = mask.float()[..., None]
            return (grid * weights).sum((1, 2)) / weights.sum((1, 2))

        red = centroid((images[:, 0] > 0) & (images[:, 1] < 0))
        green = centroid((images[:, 1] > 0) & (images[:, 0] < 0))
        t = torch.linspace(0, 1, 65)[None, :, None]
        return red[:, None] + t * (green - red)[:, None]
