"""Rollouts, deviations and the planner's cost."""

import numpy as np
import pytest
import torch

from rope_learning.dynamics.baselines import IdentityDynamics
from rope_learning.dynamics.bilstm import BiLSTMConfig, BiLSTMDynamics
from rope_learning.dynamics.rollout import (
    BatchedRollout,
    deviations,
    goal_deviation,
    rollout,
    rollout_costs,
)

pytestmark = pytest.mark.unit  # no catkin build needed (conftest.py)


def line(offset=0.0):
    s = torch.linspace(-0.4, 0.4, 65)
    return torch.stack([s + offset, torch.zeros(65)], 1)


def test_identity_rollout_repeats_the_start():
    start = line()
    nodes = torch.zeros(3, 4, dtype=torch.long)
    predicted = rollout(IdentityDynamics(), start, nodes, torch.full((3, 4, 2), 0.01))
    assert predicted.shape == (3, 4, 65, 2)
    torch.testing.assert_close(predicted, start.expand(3, 4, 65, 2))


def test_deviations_and_direction_agnostic_cost():
    a, b = line(), line(0.03)
    avg, mx = deviations(a, b)
    assert abs(float(avg) - 0.03) < 1e-6 and abs(float(mx) - 0.03) < 1e-6
    s = torch.linspace(0, 1, 65)
    curve = torch.stack([s, s**2], 1)
    assert float(goal_deviation(curve, curve.flip(0))) < 1e-7
    assert float(goal_deviation(curve, curve)) < 1e-7
    predicted = torch.stack([line(0.01), line(0.02)])[None]  # K = 1, T = 2
    costs = rollout_costs(predicted, line(), final_weight=2.0)
    assert abs(float(costs[0]) - (0.01 + 0.02 + 2 * 0.02)) < 1e-6


def test_batched_rollout_chunks_agree_with_one_batch():
    torch.manual_seed(0)
    model = BiLSTMDynamics(BiLSTMConfig(hidden=8))
    rng = np.random.default_rng(0)
    nodes = rng.integers(0, 65, (7, 3))
    deltas = rng.uniform(-0.03, 0.03, (7, 3, 2))
    goal = line(0.05).numpy()
    whole = BatchedRollout(model, max_batch=100)(line().numpy(), nodes, deltas, goal, True)
    parts = BatchedRollout(model, max_batch=3)(line().numpy(), nodes, deltas, goal, True)
    np.testing.assert_allclose(parts[0], whole[0], rtol=1e-5)
    np.testing.assert_allclose(parts[1], whole[1], rtol=1e-5, atol=1e-7)
    assert whole[1].shape == (7, 3, 65, 2)
    costs, states = BatchedRollout(model)(line().numpy(), nodes, deltas, None, False)
    assert costs is None and states is None


def test_truncated_backpropagation_keeps_the_predictions_and_cuts_the_gradients():
    torch.manual_seed(0)
    model = BiLSTMDynamics(BiLSTMConfig(hidden=8))
    rng = np.random.default_rng(1)
    nodes = torch.as_tensor(rng.integers(0, 65, (4, 6)))
    deltas = torch.as_tensor(rng.uniform(-0.03, 0.03, (4, 6, 2)), dtype=torch.float32)
    target = line(0.02)

    def loss_and_grads(detach_every):
        model.zero_grad()
        predicted = rollout(model, line(), nodes, deltas, detach_every)
        loss = ((predicted - target) ** 2).mean()
        loss.backward()
        return predicted.detach(), [p.grad.clone() for p in model.parameters()]

    plain, plain_grads = loss_and_grads(0)
    for every in (6, 9):  # at or past the rollout's length: nothing is cut
        predicted, grads = loss_and_grads(every)
        torch.testing.assert_close(predicted, plain)
        for g, h in zip(grads, plain_grads, strict=True):
            torch.testing.assert_close(g, h)
    predicted, grads = loss_and_grads(2)
    torch.testing.assert_close(predicted, plain)
    differences = [float((g - h).abs().max()) for g, h in zip(grads, plain_grads, strict=True)]
    assert max(differences) > 1e-6, "cut every 2 steps, the gradients must change"


def test_train_options_refuse_a_negative_detach_every():
    from rope_learning.dynamics.training import TrainOptions  # noqa: PLC0415

    with pytest.raises(ValueError, match="detach_every is -1"):
        TrainOptions.from_dict({"detach_every": -1}, "config.yaml")
    assert TrainOptions.from_dict({"detach_every": 10}).detach_every == 10
