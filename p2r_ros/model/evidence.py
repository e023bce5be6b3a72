"""Interaction evidence: which frames of the window show the person using something.

A per-frame head on the frame features says, for every frame, how likely the person is then in
an interaction with an object (trained from the generator's frame labels: a frame interacting
with a ground-truth target is positive; walking, standing, a pause on the floor, a detour grab
are not). A proposal's evidence is the most likely interaction among the seeds whose votes made
it: a box needs at least one frame where the person used it. Decoding can gate objectness by it
(DecodeConfig.interaction_gate), so that a window of walking and standing yields no box however
object-like its vote clusters look.

Not in the paper or the official code (docs/DEPARTURES.md).
"""

import torch
from torch import nn

from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.layers import mlp
from p2r_ros.model.points import gather


class InteractionEvidence(nn.Module):
    """The evidence stage, mixed into P2RNet: its layer is the network's own `interaction`."""

    config: P2RNetConfig
    interaction: nn.Sequential | None

    def build_interaction_head(self, c: P2RNetConfig) -> None:
        """Add the per-frame interaction head when c.interaction_head (else no layer at all)."""
        self.interaction = mlp([c.frame_channels, c.head_channels, 1]) if c.interaction_head else None

    def frame_interaction(self, features: torch.Tensor) -> torch.Tensor:
        """(B, T) logits that each frame is part of an interaction; +inf everywhere without the
        head, so that a gate built on them passes everything.
        """
        if self.interaction is None:
            return features.new_full(features.shape[:2], torch.inf)
        return self.interaction(features)[..., 0]

    @staticmethod
    def proposal_evidence(frame_logits: torch.Tensor, seeds: torch.Tensor,
                          groups: torch.Tensor) -> torch.Tensor:
        """(B, S) the highest frame logit among each proposal's votes, from the frame logits
        (B, T), the seeds' frames (B, M) and each proposal's votes (B, S, n) into the seeds.
        """
        return gather(frame_logits.gather(1, seeds), groups).amax(dim=-1)
