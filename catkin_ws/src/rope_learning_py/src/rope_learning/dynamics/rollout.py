"""Open-loop rollouts through a dynamics model, deviations (paper metrics) and the planner's cost.

Distances are per-point Euclidean distances between two 65-point states; the average deviation is
their mean and the maximum deviation their maximum (DESIGN.md). Costs compare a state with a goal
shape without a preferred end: the smaller of the deviations from the goal and from the goal read
backwards.
"""

from __future__ import annotations

import torch


def rollout(
    model: torch.nn.Module,
    start: torch.Tensor,
    grasp_nodes: torch.Tensor,
    displacements_m: torch.Tensor,
    detach_every: int = 0,
) -> torch.Tensor:
    """Rolls K sequences out in one batch.

    @param start  (K, 65, 2) or (65, 2) metres (one start shared by all K).
    @param grasp_nodes  (K, T) node indices; displacements_m (K, T, 2) metres.
    @param detach_every  N > 0: the state is detached from the graph before every N-th step
        (truncated backpropagation through the rollout; the predictions are the same).
    @return predicted states (K, T, 65, 2): the state after each action.
    """
    k, t = grasp_nodes.shape
    state = start.expand(k, -1, -1) if start.dim() == 2 else start
    states = []
    for step in range(t):
        if detach_every > 0 and step > 0 and step % detach_every == 0:
            state = state.detach()
        state = model(state, grasp_nodes[:, step], displacements_m[:, step])
        states.append(state)
    return torch.stack(states, dim=1)


def deviations(a: torch.Tensor, b: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(average, maximum) deviation over the last-but-one axis of (..., 65, 2) states, metres."""
    d = (a - b).norm(dim=-1)
    return d.mean(dim=-1), d.amax(dim=-1)


def goal_deviation(states: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """Direction-agnostic average deviation of states (..., 65, 2) from goal (65, 2), metres."""
    forward = (states - goal).norm(dim=-1).mean(dim=-1)
    backward = (states - goal.flip(0)).norm(dim=-1).mean(dim=-1)
    return torch.minimum(forward, backward)


def rollout_costs(
    predicted: torch.Tensor, goal: torch.Tensor, final_weight: float = 1.0
) -> torch.Tensor:
    """Each sequence's cost (K,), metres: the sum over its T steps of the goal deviation, plus
    ``final_weight`` times the deviation after the last step (so the end state counts twice by
    default: getting there matters more than the way)."""
    d = goal_deviation(predicted, goal)  # (K, T)
    return d.sum(dim=1) + final_weight * d[:, -1]


class BatchedRollout:
    """What the /dynamics/rollout service computes, without ROS: K sequences from one start in
    batches of at most ``max_batch`` on ``device``, each sequence's cost when there is a goal, and
    the predicted states when asked.

    @param final_weight  weight of the last step's goal deviation in the cost (rollout_costs).
    """

    def __init__(
        self,
        model: torch.nn.Module,
        device: str = "cpu",
        final_weight: float = 1.0,
        max_batch: int = 16384,
    ) -> None:
        if max_batch < 1:
            raise ValueError(f"max_batch is {max_batch}, expected at least 1")
        self.model = model.to(device).eval()
        self.device = device
        self.final_weight = final_weight
        self.max_batch = max_batch

    @torch.no_grad()
    def __call__(self, start, grasp_nodes, displacements_m, goal=None, return_states=False):
        """start (65, 2), grasp_nodes (K, T), displacements_m (K, T, 2), goal (65, 2) or None, all
        metres (numpy or torch). Returns (costs (K,) or None, states (K, T, 65, 2) or None) as
        numpy arrays."""
        start_t = torch.as_tensor(start, dtype=torch.float32, device=self.device)
        nodes_t = torch.as_tensor(grasp_nodes, dtype=torch.long, device=self.device)
        disp_t = torch.as_tensor(displacements_m, dtype=torch.float32, device=self.device)
        goal_t = (
            None if goal is None else torch.as_tensor(goal, dtype=torch.float32, device=self.device)
        )
        costs, states = [], []
        for first in range(0, nodes_t.shape[0], self.max_batch):
            part = slice(first, first + self.max_batch)
            predicted = rollout(self.model, start_t, nodes_t[part], disp_t[part])
            if goal_t is not None:
                costs.append(rollout_costs(predicted, goal_t, self.final_weight).cpu())
            if return_states:
                states.append(predicted.cpu())
        return (
            torch.cat(costs).double().numpy() if costs else None,
            torch.cat(states).double().numpy() if states else None,
        )
