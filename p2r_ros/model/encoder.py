"""The backbone of P2R-Net: from a window of skeletons to one feature vector per frame.

Every feature is translation-free (joints relative to the pelvis, the root's displacements to
nearby frames), so that one activity gives the same features wherever in the room it happens;
where the person is enters later, as the seeds' root positions (voting).

Departs from the official code (docs/DEPARTURES.md):
- the skeleton is the canonical SMPL-22 in REP 103;
- the graph partitions split neighbours by their true tree depth from the pelvis, not by the hop
  distance capped at max_hop (which files every joint beyond max_hop hops from the root, most of
  a 22-joint body at max_hop 2, into the 'root' partition).
"""

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (the usual spelling)
from torch import nn
from torch.nn.utils.fusion import fuse_linear_bn_eval

from p2r_ros.core.checks import require_count
from p2r_ros.core.skeleton import BONES, NUM_JOINTS, PARENTS, ROOT
from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.layers import ChannelShift, FlatBatchNorm, mlp


def _joint_depths() -> np.ndarray:
    """(22,) number of bones between each joint and the root."""
    depth = np.zeros(NUM_JOINTS, dtype=np.int64)
    for joint, parent in enumerate(PARENTS):  # SMPL order lists every parent before its child
        depth[joint] = 0 if parent < 0 else depth[parent] + 1
    return depth


def _hop_distances() -> np.ndarray:
    """(22, 22) number of bones on the path between two joints."""
    adjacency = np.eye(NUM_JOINTS, dtype=np.int64)
    for a, b in BONES:
        adjacency[a, b] = adjacency[b, a] = 1
    hops = np.full((NUM_JOINTS, NUM_JOINTS), NUM_JOINTS)
    reach = np.eye(NUM_JOINTS, dtype=np.int64)
    for h in range(NUM_JOINTS):
        hops[(reach > 0) & (hops == NUM_JOINTS)] = h
        reach = np.minimum(reach @ adjacency, 1)
    return hops


def spatial_partitions(max_hop: int) -> np.ndarray:
    """(1 + 2 max_hop, 22, 22) ST-GCN 'spatial' adjacency kernels A[k, source, target].

    A target joint averages over every joint within max_hop bones (itself included; columns sum
    to 1 over all kernels). Kernel 0 holds the joint itself; for each hop h, kernel 2h - 1 holds
    the neighbours h bones away that are at least as deep in the tree as the target (outward)
    and kernel 2h those nearer the root (inward), so the convolution can tell the directions apart.
    """
    require_count(max_hop, 'max_hop')
    hops = _hop_distances()
    depth = _joint_depths()
    near = (hops <= max_hop).astype(np.float64)
    normalised = near / near.sum(axis=0, keepdims=True)
    outward = depth[:, None] >= depth[None, :]  # [source, target]
    kernels = [normalised * (hops == 0)]
    for h in range(1, max_hop + 1):
        at_hop = hops == h
        kernels += [normalised * (at_hop & outward), normalised * (at_hop & ~outward)]
    return np.stack(kernels)


class GraphTemporalBlock(nn.Module):
    """Graph conv over the skeleton (learnable edge importance), then a temporal conv per joint."""

    def __init__(self, c_in: int, c_out: int, partitions: int, kernel: int,
                 residual: bool) -> None:
        """`partitions` adjacency kernels, a temporal window of `kernel` frames."""
        super().__init__()
        self.partitions = partitions
        self.kernel = kernel
        # No biases before a BatchNorm, which re-centres every channel anyway (and a broadcast
        # bias costs as much as the product on a CPU).
        self.graph = nn.Linear(c_in, partitions * c_out, bias=False)
        self.importance = nn.Parameter(torch.ones(partitions, NUM_JOINTS, NUM_JOINTS))
        self.pre_temporal = nn.Sequential(FlatBatchNorm(c_out), nn.ReLU())
        self.temporal = nn.Linear(kernel * c_out, c_out, bias=False)  # conv over `kernel` frames
        self.post_temporal = FlatBatchNorm(c_out)
        self.residual = residual

    def forward(self, x: torch.Tensor, adjacency: torch.Tensor) -> torch.Tensor:
        """(B, T, V, C_in) -> (B, T, V, C_out)."""
        b, t, v, _ = x.shape
        # Linear outputs are ordered (kernel, channel); joint and kernel then merge into the
        # contracted axis, and target joint w sums A[k, v, w] * y[v, k] over both.
        y = self.graph(x).view(b * t, v * self.partitions, -1)
        weights = (adjacency * self.importance).permute(2, 1, 0).reshape(v, -1)
        y = self.pre_temporal(torch.matmul(weights, y).view(b, t, v, -1))
        pad = self.kernel // 2
        y = F.pad(y, (0, 0, 0, 0, pad, pad))
        y = self.temporal(torch.cat([y[:, j:j + t] for j in range(self.kernel)], dim=-1))
        y = self.post_temporal(y)
        return F.relu(y + x if self.residual else y)

    def fold_batch_norms(self) -> None:
        """Fold both BatchNorms, at their eval statistics, into the layers before them, in place.

        The first comes after the adjacency product, which mixes joints but not channels: its
        scale folds into the graph Linear, its shift stays as a ChannelShift.
        """
        self.temporal = fuse_linear_bn_eval(self.temporal, self.post_temporal)
        self.post_temporal = nn.Identity()
        norm = self.pre_temporal[0]
        scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
        graph = self.graph.weight.view(self.partitions, -1, self.graph.in_features)
        graph.mul_(scale[None, :, None])  # output features are ordered (partition, channel)
        self.pre_temporal = nn.Sequential(ChannelShift(norm.bias - norm.running_mean * scale),
                                          *list(self.pre_temporal)[1:])


class PoseEncoder(nn.Module):
    """The encoder stage, mixed into P2RNet: its layers are the network's own `pose_embed`,
    `motion_embed`, `blocks` and `frame_embed` (p2r_ros.model.p2rnet says why).
    """

    adjacency: torch.Tensor
    neighbour_offsets: torch.Tensor
    pose_embed: nn.Sequential
    motion_embed: nn.Sequential
    blocks: nn.ModuleList
    frame_embed: nn.Linear

    def build_pose_encoder(self, c: P2RNetConfig) -> None:
        """Add the encoder's buffers and layers at the sizes of `c`."""
        self.register_buffer(
            'adjacency', torch.from_numpy(spatial_partitions(c.max_hop)).float(), persistent=False)
        d1, cg = c.pose_channels, c.gcn_channels
        # Relative position encoder: f2 on hip-relative joints, f1 on root displacements.
        self.pose_embed = mlp([3, d1, d1, d1])
        self.motion_embed = mlp([3, d1, d1, d1])
        offsets = torch.arange(c.temporal_neighbours) - c.temporal_neighbours // 2
        self.register_buffer('neighbour_offsets', offsets, persistent=False)
        # Spatio-temporal pose encoder.
        self.blocks = nn.ModuleList(
            GraphTemporalBlock(d1 if i == 0 else cg, cg, c.num_partitions, c.temporal_kernel,
                               residual=i > 0)
            for i in range(c.gcn_blocks))
        self.frame_embed = nn.Linear(NUM_JOINTS * cg, c.frame_channels)

    def frame_features(self, joints: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """(B, T, J, 3) joints -> (B, T, d2) per-frame pose features; joints False in mask
        (B, T, J) contribute no pose features.
        """
        b, t = joints.shape[:2]
        root = joints[:, :, ROOT]
        pose = self.pose_embed(joints - root[:, :, None])  # (B, T, J, d1)
        if mask is not None:
            pose = pose * mask[..., None].to(pose.dtype)
        neighbours = (torch.arange(t, device=joints.device)[:, None]
                      + self.neighbour_offsets).clamp(0, t - 1)
        displacement = root[:, neighbours] - root[:, :, None]  # (B, T, k, 3)
        x = pose + self.motion_embed(displacement).mean(dim=2, keepdim=True)
        for block in self.blocks:
            x = block(x, self.adjacency)
        return self.frame_embed(x.reshape(b, t, -1))
