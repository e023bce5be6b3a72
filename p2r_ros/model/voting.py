"""Voting: frames of the window become seeds, and each seed votes for where an object may be.

A seed sits at the root position of its frame; its vote moves that position by a learned offset
towards the centre of the object the person may be using then, and carries the frame's feature
with a learned residual, normalised, so that votes for one object cluster in space and agree in
feature.

Departs from the official code (docs/DEPARTURES.md): seeds spread over a blend of root arc length
and time, not arc length alone, so that standing still still gets seeds.
"""

import torch
import torch.nn.functional as F  # noqa: N812 (the usual spelling)
from torch import nn

from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.layers import mlp
from p2r_ros.model.points import gather


def sample_seeds(root: torch.Tensor, num_seeds: int, time_share: float,
                 min_path: float) -> torch.Tensor:
    """(B, num_seeds) frame indices spread evenly over a blend of root arc length and time.

    Arc length alone (the official rule) spends the seeds on walking and leaves the long still
    periods of an interaction, where the pose says the most, with a handful. Each frame gets the
    position u = (1 - share) s / max(L, L0) + (1 - (1 - share) min(1, L / L0)) t / (T - 1), where
    s is the path length so far, L the whole path and L0 = min_path: a share of the seeds is even
    in time, the rest even in arc length, and a path shorter than L0 (a person standing still,
    tracker jitter) hands its arc-length share to time continuously. Seeds go to the frames
    nearest to num_seeds even steps of u in [0, 1] (ties to the earlier frame).
    """
    if root.ndim != 3 or root.shape[-1] != 3:
        raise ValueError(f'root must have shape (B, T, 3), got {tuple(root.shape)}')
    b, t, _ = root.shape
    step = (root[:, 1:] - root[:, :-1]).norm(dim=-1)
    s = torch.cat([step.new_zeros(b, 1), step.cumsum(dim=1)], dim=1)
    length = s[:, -1:]
    floor = length.clamp(min=min_path)
    time = torch.linspace(0.0, 1.0, t, dtype=root.dtype, device=root.device)
    u = (1.0 - time_share) * s / floor + (1.0 - (1.0 - time_share) * length / floor) * time
    targets = torch.linspace(0.0, 1.0, num_seeds, dtype=root.dtype, device=root.device)
    targets = targets.expand(b, -1).contiguous()
    upper = torch.searchsorted(u.contiguous(), targets).clamp(max=t - 1)
    lower = (upper - 1).clamp(min=0)
    take_lower = (targets - u.gather(1, lower)).abs() <= (u.gather(1, upper) - targets).abs()
    return torch.where(take_lower, lower, upper)


class Voting(nn.Module):
    """The voting stage, mixed into P2RNet: its layer is the network's own `vote`."""

    config: P2RNetConfig
    vote: nn.Sequential

    def build_voting(self, c: P2RNetConfig) -> None:
        """Add the vote MLP: a shared trunk, then 3 offset channels and d2 residual feature channels."""
        d2 = c.frame_channels
        self.vote = mlp([d2, d2, d2, 3 + d2])

    def cast_votes(self, root: torch.Tensor,
                   features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Seed frames (B, M), vote positions (B, M, 3) and vote features (B, M, d2), from the
        root trajectory (B, T, 3) and the frame features (B, T, d2).
        """
        c = self.config
        with torch.no_grad():
            seeds = sample_seeds(root, c.num_seeds, c.seed_time_share, c.seed_min_path)
        seed_features = gather(features, seeds)  # (B, M, d2)
        vote = self.vote(seed_features)
        vote_xyz = gather(root, seeds) + vote[..., :3]
        vote_features = F.normalize(seed_features + vote[..., 3:], dim=-1)
        return seeds, vote_xyz, vote_features
