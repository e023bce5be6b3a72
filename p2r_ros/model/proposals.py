"""Proposals: votes clustered into candidate objects, each scored as an object and a class.

Furthest point sampling spreads the proposals over the votes, a ball around each pick gathers
the votes for the same object, and a max-pool over the ball makes the proposal's feature, which
the heads here (objectness, class) and the box decoders (mixture) read.

Departs from the official code (docs/DEPARTURES.md):
- proposals stay in FPS pick order (proposal slot k is the same cluster in every hypothesis);
- a proposal's centre, to which the box's centre offset is added, is the centroid of the votes
  within cluster_radius of the vote FPS picked, not that vote alone;
- with scene_context (the small preset), a proposal also sees the whole window's features;
- there are 17 class logits (p2r_ros.core.classes), not 22.
"""

import torch
from torch import nn

from p2r_ros.core.classes import NUM_CLASSES
from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.layers import mlp
from p2r_ros.model.points import ball_groups, furthest_point_sample, gather


class Proposals(nn.Module):
    """The proposal stage, mixed into P2RNet: its layers are the network's own `aggregate`,
    `scene` and `objectness_class`.
    """

    config: P2RNetConfig
    aggregate: nn.Sequential
    scene: nn.Sequential | None
    objectness_class: nn.Sequential

    def build_proposals(self, c: P2RNetConfig) -> None:
        """Add the aggregation MLP, the scene context (if c.scene_context) and the heads."""
        d2, h = c.frame_channels, c.head_channels
        # Vote aggregation: shared MLP (ReLU, no BN) before the max-pool over each ball.
        self.aggregate = nn.Sequential(nn.Linear(d2, d2), nn.ReLU(), nn.Linear(d2, d2), nn.ReLU())
        # Scene context: the window's max-pooled frame features, added to every proposal's, so that
        # a proposal's class can follow from the rest of the activity (a tall reach among kitchen
        # interactions is more likely a fridge than a bookshelf). The last layer starts at zero,
        # so a network without it can be fine-tuned into one that starts out computing the same.
        self.scene = None
        if c.scene_context:
            self.scene = nn.Sequential(nn.Linear(d2, d2), nn.ReLU(), nn.Linear(d2, d2))
            nn.init.zeros_(self.scene[-1].weight)
            nn.init.zeros_(self.scene[-1].bias)
        self.objectness_class = mlp([d2, h, h, 2 + NUM_CLASSES])

    def propose(self, vote_xyz: torch.Tensor, vote_features: torch.Tensor,
                frame_features: torch.Tensor,
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        """The vote FPS picked for each proposal (B, S), the votes in each proposal's ball
        (B, S, cluster_size), the proposals' centres (B, S, 3) and features (B, S, d2), from the
        votes (B, M, 3), their features (B, M, d2) and the frame features (B, T, d2).
        """
        c = self.config
        with torch.no_grad():
            picks = furthest_point_sample(vote_xyz, c.num_proposals)
            picked = gather(vote_xyz, picks)
        # A cluster's centre is the centroid of its ball's votes, not the one vote FPS picked:
        # each vote is a noisy guess at the same object centre, and the mean of the guesses is
        # a better one (docs/DEPARTURES.md). The box losses reach the votes through it.
        groups, centres = ball_groups(vote_xyz, picked, c.cluster_radius, c.cluster_size)
        # Every layer of the aggregation acts per vote, so it runs on the M votes before the
        # S x n gather (8x fewer rows in the small preset: 1.37 -> 0.75 ms a window on one core)
        # instead of on every grouped copy: the same function, the same floats.
        features = gather(self.aggregate(vote_features), groups).amax(dim=2)  # (B, S, d2)
        if self.scene is not None:
            features = features + self.scene(frame_features.amax(dim=1))[:, None]
        return picks, groups, centres, features

    def objectness_and_class(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Objectness logits (B, S, 2), [not an object, object], and class logits (B, S, 17)."""
        heads = self.objectness_class(features)
        return heads[..., :2], heads[..., 2:]
