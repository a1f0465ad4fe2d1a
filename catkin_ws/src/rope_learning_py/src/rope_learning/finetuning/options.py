"""The options of self-supervised finetuning (the YAML's ``finetuning`` section): the variant
(``MODES``), the curriculum and temporal terms, the image loss and the optimisation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from rope_learning.training.run import options_from_dict

MODES = ("batch_norm", "image_loss", "curriculum", "curriculum_temporal")


@dataclass
class FinetuneOptions:
    epochs: int = 8
    pairs_per_batch: int = 24  # units per batch: 24 pairs are the paper's 48 images
    learning_rate: float = 1e-4
    mode: str = "curriculum_temporal"
    quantile: float = 0.10
    relax_factor: float = 0.98
    relax_patience: int = 2
    temporal_weight: float = 0.01  # per pixel^2 of mean squared point distance
    sigma_px: float = 2.0
    loss: str = "gmm"
    # The refiner clips dL/dP so that covered background-coloured pixels exert no force (an
    # occluder is not pushed away). Over thousands of network updates that lets chains grow over
    # the background for free: with clipping, chains came out 1.6-3 times the rope's length in
    # zigzags. Finetuning uses the unclipped gradient; the curriculum keeps the occluded frames out.
    clip_occlusion: bool = False
    augment: bool = True  # the same symmetry of the square for both frames of a pair
    # The batch norms keep the pretrained network's statistics: eval mode through the forward
    # passes of training, and no recalibration after an epoch (the batch_norm mode then changes
    # nothing). Tried because recalibrating on the 630 training frames cost the recoloured
    # pretraining 28 % of its test RMS; frozen, the weights drift from the statistics and it was
    # worse still (results/finetuning, the ablation from the recoloured pretraining).
    freeze_batch_norm: bool = False
    grad_clip: float = 5.0
    seed: int = 0
    threads: int = 0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode is '{self.mode}', expected one of {', '.join(MODES)}")
        if not 0.0 < self.quantile <= 1.0:
            raise ValueError(f"quantile is {self.quantile}, expected in (0, 1]")
        if not self.sigma_px > 0.0:
            raise ValueError(f"sigma_px is {self.sigma_px}, expected > 0")
        if not 0.0 < self.relax_factor <= 1.0:
            raise ValueError(f"relax_factor is {self.relax_factor}, expected in (0, 1]")
        if self.pairs_per_batch < 1 or self.epochs < 1:
            raise ValueError(
                f"pairs_per_batch is {self.pairs_per_batch} and epochs {self.epochs}: "
                "expected at least 1"
            )

    @classmethod
    def from_dict(cls, values: dict[str, Any], source: str = "options") -> FinetuneOptions:
        return options_from_dict(cls, values, source)
