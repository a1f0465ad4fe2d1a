"""The bi-LSTM dynamics against a hand-written recurrence, and its symmetries."""

import math

import numpy as np
import pytest
import torch

from rope_learning.dynamics.baselines import ChainGraphDynamics, MLPDynamics
from rope_learning.dynamics.bilstm import BiLSTMConfig, BiLSTMDynamics
from rope_learning.dynamics.features import (
    apply_planar_transform,
    local_shape,
    node_features,
    random_planar_transform,
)

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def random_rope(batch: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    angles = torch.cumsum(0.3 * torch.randn(batch, 64, generator=g), 1)
    steps = 0.0125 * torch.stack([torch.cos(angles), torch.sin(angles)], -1)
    start = 0.2 * torch.randn(batch, 1, 2, generator=g)
    return torch.cat([start, start + torch.cumsum(steps, 1)], 1).double()


def sigmoid(x):
    return 1.0 / (1.0 + math.exp(-x))


def relu6(x):
    return min(max(x, 0.0), 6.0)


def reference_pass(x, w_ih, w_hh, b):
    """The ReLU6 LSTM written out scalar by scalar: x (N, F) -> h (N, H); gates i, f, o, g."""
    n, hidden = x.shape[0], w_hh.shape[0]
    h, c, out = [0.0] * hidden, [0.0] * hidden, []
    for i in range(n):
        gates = [
            b[j]
            + sum(x[i, f] * w_ih[f, j] for f in range(x.shape[1]))
            + sum(h[k] * w_hh[k, j] for k in range(hidden))
            for j in range(4 * hidden)
        ]
        new_h, new_c = [], []
        for u in range(hidden):
            gi, gf = sigmoid(gates[u]), sigmoid(gates[hidden + u])
            go, gg = sigmoid(gates[2 * hidden + u]), relu6(gates[3 * hidden + u])
            new_c.append(gf * c[u] + gi * gg)
            new_h.append(go * relu6(new_c[-1]))
        h, c = new_h, new_c
        out.append(h)
    return np.array(out)


@pytest.mark.parametrize("symmetric", [True, False])
def test_cell_matches_reference_recurrence(symmetric):
    torch.manual_seed(3)
    model = BiLSTMDynamics(BiLSTMConfig(hidden=3, symmetric=symmetric)).double()
    with torch.no_grad():  # larger weights than the initialisation, so ReLU6 clips somewhere
        for p in (model.w_ih, model.w_hh, model.bias):
            p.mul_(4.0)
    x = torch.randn(1, 6, model.w_ih.shape[1], dtype=torch.float64) * 2.0
    z_left, z_right = model.passes(x)
    w_ih, w_hh, b = (p.detach().numpy() for p in (model.w_ih, model.w_hh, model.bias))
    xn = x[0].numpy()
    left = reference_pass(xn, w_ih[0], w_hh[0], b[0])
    right = reference_pass(xn[::-1], w_ih[-1], w_hh[-1], b[-1])[::-1]
    np.testing.assert_allclose(z_left[0].detach().numpy(), left, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(z_right[0].detach().numpy(), right, rtol=1e-12, atol=1e-12)
    assert left.max() > 0.0
    y = model.displacement(x)[0].detach().numpy()
    w_out = model.w_out.detach().numpy()
    expected = left @ w_out[0] + right @ w_out[-1] + model.w_in(x)[0].detach().numpy()
    np.testing.assert_allclose(y, expected, rtol=1e-12, atol=1e-12)


def test_features_mark_only_the_grasped_node():
    points = random_rope(2, 0)
    x = node_features(
        points, torch.tensor([3, 60]), torch.tensor([[0.02, 0.0], [0.0, 0.0]]), 0.25, 0.02
    )
    assert x.shape == (2, 65, 5)
    np.testing.assert_allclose(x[0, 3, 2:], [1.0, 0.0, 1.0], rtol=1e-6)
    assert float(x[0, :, 4].sum()) == 1.0
    assert float(x[0, :, 2:4].abs().sum()) == pytest.approx(1.0, rel=1e-6)
    assert x[1, :, 2:].abs().sum() == 0.0  # a zero displacement: f = 0 too
    np.testing.assert_allclose(x[..., :2].mean(1), 0.0, atol=1e-12)


def test_local_shape_is_the_same_read_from_either_end():
    points = random_rope(2, 4)
    shape = local_shape(points, 0.02)
    torch.testing.assert_close(local_shape(points.flip(1), 0.02), shape.flip(1))
    # A straight rope along x: no curvature, tangent outer product (t_x^2, 0, 0) inside.
    line = torch.stack(
        [torch.linspace(0, 0.64, 65, dtype=torch.float64), torch.zeros(65).double()], 1
    )[None]
    inner = local_shape(line, 0.01)[0, 1:-1]
    torch.testing.assert_close(inner[:, :2], torch.zeros(63, 2, dtype=torch.float64))
    torch.testing.assert_close(inner[:, 2:], torch.tensor([[1.0, 0.0, 0.0]]).double().expand(63, 3))


def test_symmetric_model_reverses_with_the_rope():
    torch.manual_seed(0)
    model = BiLSTMDynamics(BiLSTMConfig(hidden=8, symmetric=True)).double()
    points, nodes = random_rope(4, 1), torch.tensor([0, 10, 32, 64])
    deltas = torch.full((4, 2), 0.02, dtype=torch.float64)
    forward = model(points, nodes, deltas)
    backward = model(points.flip(1), 64 - nodes, deltas)
    np.testing.assert_allclose(backward.flip(1).detach(), forward.detach(), rtol=0, atol=1e-12)


def test_paper_model_has_separate_passes():
    torch.manual_seed(0)
    model = BiLSTMDynamics(BiLSTMConfig(hidden=8, symmetric=False)).double()
    points, nodes = random_rope(2, 1), torch.tensor([5, 20])
    deltas = torch.full((2, 2), 0.02, dtype=torch.float64)
    forward = model(points, nodes, deltas)
    backward = model(points.flip(1), 64 - nodes, deltas).flip(1)
    assert (forward - backward).abs().max() > 1e-6


@pytest.mark.parametrize(
    "make", [lambda: BiLSTMDynamics(BiLSTMConfig(hidden=8)), MLPDynamics, ChainGraphDynamics]
)
def test_models_are_translation_equivariant(make):
    torch.manual_seed(1)
    model = make().double()
    points, nodes = random_rope(3, 2), torch.tensor([1, 30, 63])
    deltas = torch.tensor([[0.01, 0.0], [0.0, -0.03], [0.02, 0.02]], dtype=torch.float64)
    shift = torch.tensor([0.3, -0.2], dtype=torch.float64)
    moved = model(points + shift, nodes, deltas)
    np.testing.assert_allclose(
        moved.detach(), (model(points, nodes, deltas) + shift).detach(), atol=1e-12
    )


def test_planar_transforms_are_rotations_or_reflections():
    t = random_planar_transform(100, torch.Generator().manual_seed(0))
    np.testing.assert_allclose(
        t @ t.transpose(1, 2), np.broadcast_to(np.eye(2), (100, 2, 2)), atol=1e-6
    )
    dets = torch.linalg.det(t)
    assert ((dets - 1).abs() < 1e-5).sum() > 20 and ((dets + 1).abs() < 1e-5).sum() > 20
    v = torch.tensor([[[1.0, 0.0]]]).expand(100, 1, 2)
    np.testing.assert_allclose(apply_planar_transform(t, v)[:, 0], t[:, :, 0], atol=1e-6)


def test_a_node_never_steps_farther_than_the_cap():
    model = MLPDynamics().double()
    with torch.no_grad():
        model.net[-1].bias.fill_(100.0)  # 2 m per node, far beyond anything physical
    points = random_rope(2, 5)
    moved = model(points, torch.tensor([0, 1]), torch.full((2, 2), 0.02, dtype=torch.float64))
    steps = (moved - points).norm(dim=-1)
    np.testing.assert_allclose(steps.detach(), model.config.max_step_m, rtol=1e-9)
