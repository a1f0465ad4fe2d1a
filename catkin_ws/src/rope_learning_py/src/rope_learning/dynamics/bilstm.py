"""Bi-directional LSTM rope dynamics (paper Sec. III-C, Appendix III).

The LSTM runs along the rope's nodes, not along time: one pass from node 0 to node 64 and one from
64 to 0, so each node's hidden state sums up the chain on its side, the way forces travel along a
mass-spring chain (the model's prior). Each cell uses ReLU6 where a standard LSTM uses tanh:

    (i, f, o, g) = W_x x_i + W_h h_{i-1} + b,   i, f, o <- sigmoid(i, f, o),   g <- relu6(g)
    c_i = f * c_{i-1} + i * g,   h_i = o * relu6(c_i)

and node i's displacement is y_i = w_L z^L_i + w_R z^R_i + w_I x_i (+ bias), with z^L, z^R the two
passes' hidden states and x_i the inputs of :mod:`rope_learning.dynamics.features`.

With ``symmetric`` the two passes share one cell and w_L = w_R: a rope has no preferred end, and
then reversing the node order of the input reverses the prediction exactly.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import torch
from torch import nn
from torch.nn.functional import relu6

from rope_learning.dynamics.features import feature_count, features_for, step_from_displacement


@dataclass(frozen=True)
class BiLSTMConfig:
    hidden: int = 64
    symmetric: bool = True
    position_scale_m: float = 0.25
    action_scale_m: float = 0.02
    local_features: bool = True
    max_step_m: float = 0.1

    def to_dict(self) -> dict:
        return {"model": "bilstm", **asdict(self)}


PRESETS = {
    # The paper's 256 units, separate weights for the two passes (for a GPU).
    "paper": BiLSTMConfig(hidden=256, symmetric=False),
    # 32 units with tied passes: a K = 990, T = 10 rollout within the planner's 1 s on 2 cores.
    "cpu": BiLSTMConfig(hidden=32, symmetric=True),
}


def relu6_lstm_step(
    x: torch.Tensor, h: torch.Tensor, c: torch.Tensor, w_x: torch.Tensor, w_hh: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """One ReLU6 LSTM step for D passes at once: x (D, B, F + 1) with a last column of ones,
    h and c (D, B, H), w_x (D, F + 1, 4H) the input weights with the bias as last row,
    w_hh (D, H, 4H). Returns (h, c).

    The input projection is done here, step by step, rather than for all nodes up front: for the
    planner's batches the up-front (2, B, N, 4H) tensor is tens of MB that every step then reads
    strided, which costs more than these small matrix products."""
    hidden = h.shape[-1]
    gates = torch.bmm(x, w_x).baddbmm_(h, w_hh)
    sig = torch.sigmoid(gates[..., : 3 * hidden])  # i, f, o in one call: the step is memory-bound
    c = torch.addcmul(
        sig[..., hidden : 2 * hidden] * c, sig[..., :hidden], relu6(gates[..., 3 * hidden :])
    )
    h = sig[..., 2 * hidden :] * relu6(c)
    return h, c


class BiLSTMDynamics(nn.Module):
    """Next rope state from the state and one action; see the module docstring."""

    def __init__(self, config: BiLSTMConfig | None = None) -> None:
        super().__init__()
        config = config or BiLSTMConfig()
        self.config = config
        passes = 1 if config.symmetric else 2
        h = config.hidden
        bound = 1.0 / math.sqrt(h)
        features = feature_count(config.local_features)
        self.w_ih = nn.Parameter(torch.empty(passes, features, 4 * h).uniform_(-bound, bound))
        self.w_hh = nn.Parameter(torch.empty(passes, h, 4 * h).uniform_(-bound, bound))
        bias = torch.zeros(passes, 4 * h)
        bias[:, h : 2 * h] = 1.0  # forget gates start open
        self.bias = nn.Parameter(bias)
        self.w_out = nn.Parameter(torch.empty(passes, h, 2).uniform_(-0.1 * bound, 0.1 * bound))
        self.w_in = nn.Linear(features, 2)

    def _weights(self):
        w_x = torch.cat([self.w_ih, self.bias[:, None, :]], 1)  # bias as the last input row
        w_hh, w_out = self.w_hh, self.w_out
        if self.config.symmetric:
            w_x, w_hh, w_out = (w.expand(2, -1, -1) for w in (w_x, w_hh, w_out))
        return w_x, w_hh, w_out

    def _sequences(self, x: torch.Tensor) -> torch.Tensor:
        """(N, 2, B, F + 1): at step i, pass 0 reads node i and pass 1 reads node N-1-i."""
        ones = x.new_ones(x.shape[0], x.shape[1], 1)
        x1 = torch.cat([x, ones], -1)
        return torch.stack([x1, x1.flip(1)]).permute(2, 0, 1, 3).contiguous()

    def _scan(self, x: torch.Tensor, head: torch.Tensor | None = None) -> torch.Tensor:
        """Runs both passes over x (B, N, F) in step order. Returns the hidden states (2, B, N, H),
        or with ``head`` (2, H, K) each state times it, (2, B, N, K), without keeping the states.
        Index 1 along the last-but-two axis is the pass's step, so pass 1 is in reverse node
        order."""
        batch, nodes, _ = x.shape
        sequences = self._sequences(x)
        w_x, w_hh, _ = self._weights()
        h = x.new_zeros(2, batch, self.config.hidden)
        c = torch.zeros_like(h)
        outputs = []
        for i in range(nodes):
            h, c = relu6_lstm_step(sequences[i], h, c, w_x, w_hh)
            outputs.append(h if head is None else torch.bmm(h, head))
        return torch.stack(outputs, dim=2)

    def passes(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Runs both passes over x (B, N, F); returns z^L and z^R (B, N, H), both in node order."""
        z = self._scan(x)
        return z[0], z[1].flip(1)

    def displacement(self, x: torch.Tensor) -> torch.Tensor:
        """y (B, N, 2): each node's displacement in units of action_scale_m. The two passes' terms
        w_L z^L_i and w_R z^R_i are formed step by step (the hidden states are never stored)."""
        terms = self._scan(x, self._weights()[2])  # (2, B, N, 2)
        return terms[0] + terms[1].flip(1) + self.w_in(x)

    def forward(
        self, points: torch.Tensor, grasp_node: torch.Tensor, displacement_m: torch.Tensor
    ) -> torch.Tensor:
        """points (B, 65, 2) metres, grasp_node (B,) int, displacement_m (B, 2) metres ->
        the next points (B, 65, 2) metres."""
        cfg = self.config
        x = features_for(cfg, points, grasp_node, displacement_m)
        return step_from_displacement(
            points, self.displacement(x), cfg.action_scale_m, cfg.max_step_m
        )
