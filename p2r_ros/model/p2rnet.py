"""P2R-Net (Pose2Room, ECCV 2022) in one file: the preset configs, the modules, the forward passes.

joints (B, T, 22, 3) -> relative position encoder -> ST-GCN pose encoder -> per-frame features
-> seeds (frames spread along the root path) -> votes (root + offset, L2-normalised features)
-> furthest point sampling + ball query on the votes -> proposal features -> objectness, class and
mode scores of three probabilistic mixture decoders (centre offset, log size, (sin, cos) yaw).

The expensive part (everything up to the mode scores) runs once in `encode`; the mixture decoders
then turn the same Encoding into a maximum-likelihood layout (`decode_ml`), the stochastic draw
the losses train on (`decode_train`) or any number of sampled hypotheses (`decode_samples`), so n
hypotheses cost one encoder pass and n cheap draws.

Where this departs from the official code, deliberately (docs/DEPARTURES.md):
- the skeleton is the canonical SMPL-22 in REP 103, and there are 17 class logits, not 22;
- the graph partitions split neighbours by their true tree depth from the pelvis, not by the hop
  distance capped at max_hop (which files every joint beyond max_hop hops from the root, most of
  a 22-joint body at max_hop 2, into the 'root' partition);
- seeds spread over a blend of arc length and time, so that standing still still gets seeds;
- the mode scores start at pi = 1/P (the last bias at logit(1/P)), not 1/2: the scores then sum
  to ~1, so an untrained decoder outputs about the mean of its modes (a plausible box) instead
  of the sum of P/2 of them (log sizes of -10 and less), and the training draw's initial noise
  has a std of ~sigma / sqrt(P) instead of ~sigma sqrt(P) / 2 (3.5 at P = 50): that noise shook
  the votes off the objects through the centre loss. Overfitting 4 hand-made sequences
  (test_model.py, lr 3e-3, two seeds), with pi = 1/2 37 and 88 of the first 150 steps had no
  positive proposal and the loss averaged 21-27 over steps 100-125 (from ~300); with 1/P every
  step had positives and the loss averaged 1.0-1.1 (from 11-13);
- FPS has no origin skip, proposals stay in FPS pick order, every tensor is float32, validation
  uses the deterministic decoder, and the number of draws per hypothesis comes from the preset;
- a proposal's centre, to which the box's centre offset is added, is the centroid of the votes
  within cluster_radius of the vote FPS picked, not that vote alone.
"""

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import ClassVar, Self

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (the usual spelling)
from torch import nn
from torch.nn.utils.fusion import fuse_linear_bn_eval

from p2r_ros.core.classes import NUM_CLASSES
from p2r_ros.core.resources import load_config
from p2r_ros.core.skeleton import BONES, NUM_JOINTS, PARENTS, ROOT

PRESETS: tuple[str, ...] = ('small', 'paper')


# --- Presets ----------------------------------------------------------------------------------

def preset_section(name: str, section: str) -> dict:
    """The mapping under `section` in config/model_<name>.yaml."""
    if name not in PRESETS:
        raise ValueError(f'unknown model preset {name!r}; known: {", ".join(PRESETS)}')
    data = load_config(f'model_{name}.yaml')
    if not isinstance(data.get(section), dict):
        raise ValueError(f'model preset {name!r} has no {section!r} mapping')
    return data[section]


def _coerce(value: object, kind: object, where: str) -> object:
    """A YAML value as the dataclass field type `kind`, or a ValueError naming the field."""
    if kind is bool:
        ok = isinstance(value, bool)
    elif kind is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif kind is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
    else:  # tuple[int, ...], the only container a preset holds
        ok = (isinstance(value, list | tuple)
              and all(isinstance(v, int) and not isinstance(v, bool) for v in value))
        value = tuple(value) if ok else value
    if not ok:
        raise ValueError(f'{where} must be of type {getattr(kind, "__name__", kind)}, '
                         f'got {value!r}')
    return value


class PresetSection:
    """A frozen dataclass filled from one section of a model preset, every field given there.

    Requiring every field (no defaults in code) keeps config/model_*.yaml the one place a number
    is written down.
    """

    SECTION: ClassVar[str] = ''

    @classmethod
    def from_mapping(cls, data: Mapping[str, object], where: str = 'config') -> Self:
        """Build from a mapping of field name to value, rejecting unknown and missing keys."""
        if not isinstance(data, Mapping):
            raise ValueError(f'{where} must be a mapping, got {type(data).__name__}')
        names = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(names))
        missing = [n for n in names if n not in data]
        if unknown:
            raise ValueError(f'{where} has unknown keys {unknown}; known: {names}')
        if missing:
            raise ValueError(f'{where} lacks keys {missing}')
        return cls(**{f.name: _coerce(data[f.name], f.type, f'{where}.{f.name}')
                      for f in fields(cls)})

    @classmethod
    def from_preset(cls, name: str) -> Self:
        """The section of preset `name` ('small' or 'paper'); unknown names raise ValueError."""
        return cls.from_mapping(preset_section(name, cls.SECTION), f'model_{name}.{cls.SECTION}')


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


@dataclass(frozen=True)
class P2RNetConfig(PresetSection):
    """Network sizes. Paper symbols: N = num_frames, d1 = pose_channels, k = temporal_neighbours,
    d2 = frame_channels, M = num_seeds, V = num_proposals, P = num_modes, N_s = num_draws.
    """

    SECTION: ClassVar[str] = 'model'

    num_frames: int
    pose_channels: int
    temporal_neighbours: int
    gcn_blocks: int
    gcn_channels: int
    temporal_kernel: int
    max_hop: int
    frame_channels: int
    num_seeds: int
    seed_time_share: float  # share of the seeds spread evenly in time rather than arc length
    seed_min_path: float  # metres: a root path shorter than this counts as standing still
    num_proposals: int
    cluster_radius: float
    cluster_size: int
    head_channels: int
    num_modes: int
    num_draws: int
    scene_context: bool  # proposals also see the whole window's pooled features (not in the paper)

    # Fields newer than some saved checkpoints, with the value that rebuilds the network those
    # checkpoints were trained as (Predictor.load fills them in when a checkpoint lacks them).
    LEGACY: ClassVar[dict[str, object]] = {'scene_context': False}

    def __post_init__(self) -> None:
        """Reject sizes the network cannot be built with, naming the field."""
        for f in fields(self):
            value = getattr(self, f.name)
            if f.type is int:
                _require(isinstance(value, int) and value >= 1,
                         f'P2RNetConfig.{f.name} must be a positive integer, got {value!r}')
        _require(self.temporal_kernel % 2 == 1,
                 f'temporal_kernel must be odd (to keep T), got {self.temporal_kernel}')
        _require(self.num_modes >= 2, f'num_modes must be at least 2, got {self.num_modes}')
        _require(self.num_proposals <= self.num_seeds,
                 f'num_proposals ({self.num_proposals}) exceeds num_seeds ({self.num_seeds})')
        _require(0.0 <= self.seed_time_share <= 1.0,
                 f'seed_time_share must be in [0, 1], got {self.seed_time_share}')
        _require(self.seed_min_path > 0.0,
                 f'seed_min_path must be positive, got {self.seed_min_path}')
        _require(self.cluster_radius > 0.0,
                 f'cluster_radius must be positive, got {self.cluster_radius}')

    @property
    def num_partitions(self) -> int:
        """K adjacency kernels of the graph convolution: self, then inward/outward per hop."""
        return 1 + 2 * self.max_hop


@dataclass(frozen=True)
class TrainConfig(PresetSection):
    """Optimiser and schedule of a preset (Adam with decoupled weight decay, step decay)."""

    SECTION: ClassVar[str] = 'train'

    batch_size: int
    lr: float
    weight_decay: float
    epochs: int
    milestones: tuple[int, ...]
    gamma: float

    def __post_init__(self) -> None:
        """Reject schedules that cannot run, naming the field."""
        _require(self.batch_size >= 1, f'batch_size must be >= 1, got {self.batch_size}')
        _require(self.lr > 0.0, f'lr must be positive, got {self.lr}')
        _require(self.weight_decay >= 0.0, f'weight_decay must be >= 0, got {self.weight_decay}')
        _require(self.epochs >= 1, f'epochs must be >= 1, got {self.epochs}')
        _require(list(self.milestones) == sorted(set(self.milestones))
                 and all(0 < m < self.epochs for m in self.milestones),
                 f'milestones must rise strictly within (0, epochs), got {self.milestones}')
        _require(0.0 < self.gamma <= 1.0, f'gamma must be in (0, 1], got {self.gamma}')


# --- Skeleton graph ---------------------------------------------------------------------------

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
    if not isinstance(max_hop, int) or max_hop < 1:
        raise ValueError(f'max_hop must be a positive integer, got {max_hop!r}')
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


# --- Point-set operations (pure PyTorch, batched, deterministic) ------------------------------

def furthest_point_sample(points: torch.Tensor, n: int) -> torch.Tensor:
    """(B, n) indices of n points picked greedily furthest from those already picked.

    Starts at index 0 and breaks ties towards the lower index, so the same points always give
    the same picks in the same order: proposal slot k is the same cluster in every hypothesis.
    """
    if points.ndim != 3:
        raise ValueError(f'points must have shape (B, N, D), got {tuple(points.shape)}')
    b, count, _ = points.shape
    if not 1 <= n <= count:
        raise ValueError(f'cannot pick {n} points out of {count}')
    picked = torch.zeros(b, n, dtype=torch.long, device=points.device)
    nearest = torch.full((b, count), math.inf, dtype=points.dtype, device=points.device)
    rows = torch.arange(b, device=points.device)
    last = torch.zeros(b, dtype=torch.long, device=points.device)
    for i in range(1, n):
        d = (points - points[rows, last][:, None]).square().sum(-1)
        nearest = torch.minimum(nearest, d)
        last = nearest.argmax(dim=1)
        picked[:, i] = last
    return picked


def _check_ball(points: torch.Tensor, centres: torch.Tensor, radius: float) -> None:
    if points.ndim != 3 or centres.ndim != 3 or points.shape[0] != centres.shape[0]:
        raise ValueError(f'points (B, N, D) and centres (B, S, D) must share B, got '
                         f'{tuple(points.shape)} and {tuple(centres.shape)}')
    if radius <= 0:
        raise ValueError(f'radius must be positive, got {radius}')


def _in_ball(points: torch.Tensor, centres: torch.Tensor, radius: float) -> torch.Tensor:
    """(B, S, N) bool: point n counts for centre s when its squared distance is strictly below
    radius^2; the one rule of ball_query and ball_centroids, computed once where both are needed.
    """
    return torch.cdist(centres, points).square() < radius * radius


def _first_hits(inside: torch.Tensor, nsample: int) -> torch.Tensor:
    """ball_query's groups from its (B, S, N) in-ball mask."""
    count = inside.shape[-1]
    order = torch.arange(count, device=inside.device).expand_as(inside)
    keys = torch.where(inside, order, count)
    first = keys.topk(min(nsample, count), dim=-1, largest=False, sorted=True).values
    if nsample > count:
        first = torch.cat([first, first.new_full((*first.shape[:2], nsample - count), count)], -1)
    head = first[..., :1]
    head = torch.where(head == count, 0, head)
    return torch.where(first == count, head, first)


def _centroids(points: torch.Tensor, inside: torch.Tensor) -> torch.Tensor:
    """ball_centroids from its (B, S, N) in-ball mask."""
    weights = inside.to(points.dtype)
    return (weights @ points) / weights.sum(-1, keepdim=True).clamp(min=1.0)


def ball_query(points: torch.Tensor, centres: torch.Tensor, radius: float,
               nsample: int) -> torch.Tensor:
    """(B, S, nsample) indices of the first nsample points (in index order) within radius.

    A point counts when its squared distance is strictly below radius^2. Groups with fewer hits
    repeat their first hit; a centre with no point in range (not one of the points) gets index 0.
    """
    _check_ball(points, centres, radius)
    if nsample < 1:
        raise ValueError(f'nsample must be positive, got {nsample}')
    return _first_hits(_in_ball(points, centres, radius), nsample)


def ball_centroids(points: torch.Tensor, centres: torch.Tensor, radius: float) -> torch.Tensor:
    """(B, S, D) mean of all points strictly within radius of each centre (B, S, D).

    A centre with no point in range gets the origin; P2R-Net's centres are points themselves, so
    each counts at least itself. Differentiable in points; which points count is not.
    """
    _check_ball(points, centres, radius)
    return _centroids(points, _in_ball(points, centres, radius))


def _gather(values: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
    """Rows of values (B, N, ...) at index (B, ...): (B, *index.shape[1:], ...)."""
    rows = torch.arange(values.shape[0], device=values.device).view(-1, *[1] * (index.ndim - 1))
    return values[rows, index]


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


# --- Modules ----------------------------------------------------------------------------------

# Every tensor is channels-last, (..., C), so that every layer is a matrix product over the last
# axis with no transposes: on one CPU core that makes the graph convolution about 5x faster than
# the channels-first 1x1 convolution and einsum of the reference layout (0.8 vs 4.4 ms per block
# of the small preset, measured).

class _FlatBatchNorm(nn.BatchNorm1d):
    """BatchNorm over the last axis of (..., C), statistics pooled over all leading axes."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise (..., C) per channel."""
        return super().forward(x.reshape(-1, x.shape[-1])).view(x.shape)


def _mlp(widths: list[int]) -> nn.Sequential:
    """Shared MLP over the last axis: Linear (no bias) + BN + ReLU, then a biased Linear."""
    layers: list[nn.Module] = []
    for c_in, c_out in zip(widths[:-2], widths[1:-1], strict=True):
        layers += [nn.Linear(c_in, c_out, bias=False), _FlatBatchNorm(c_out), nn.ReLU()]
    layers.append(nn.Linear(widths[-2], widths[-1]))
    return nn.Sequential(*layers)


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
        self.pre_temporal = nn.Sequential(_FlatBatchNorm(c_out), nn.ReLU())
        self.temporal = nn.Linear(kernel * c_out, c_out, bias=False)  # conv over `kernel` frames
        self.post_temporal = _FlatBatchNorm(c_out)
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


class MixtureDecoder(nn.Module):
    """Probabilistic mixture decoder for one regression target of D dimensions.

    Per proposal an MLP gives P independent sigmoid mode scores pi; the P Gaussians (mu, sigma)
    are global learned embeddings. Training draws sum_k pi_k (mu_k + sigma_k eps_k); the
    maximum-likelihood output is sum_k pi_k mu_k; a sampled hypothesis gates each mode with
    b_k ~ Bernoulli(pi_k) and averages num_draws such draws.
    """

    def __init__(self, c_in: int, hidden: int, modes: int, mu: torch.Tensor) -> None:
        """Start from mode means mu (modes, D) and log sigma 0 (sigma = 1)."""
        super().__init__()
        self.scores = _mlp([c_in, hidden, hidden, hidden, modes])
        # Scores start at 1 / P, summing to ~1 (see the module docstring).
        nn.init.constant_(self.scores[-1].bias, -math.log(modes - 1))
        self.mu = nn.Parameter(mu.to(torch.float32).clone())
        self.log_sigma = nn.Parameter(torch.zeros_like(self.mu))

    def mode_scores(self, features: torch.Tensor) -> torch.Tensor:
        """(B, S, C) proposal features -> (B, S, P) mode scores in (0, 1)."""
        return torch.sigmoid(self.scores(features))

    def ml(self, pi: torch.Tensor) -> torch.Tensor:
        """(B, S, D) expectation of the sampler with the noise and the gates at their means."""
        return pi @ self.mu

    def train_draw(self, pi: torch.Tensor, generator: torch.Generator | None) -> torch.Tensor:
        """(B, S, D) one reparameterised draw, independent per proposal and mode."""
        eps = torch.randn((*pi.shape, self.mu.shape[1]), generator=generator,
                          device=pi.device, dtype=pi.dtype)
        return pi @ self.mu + torch.einsum('bsp,pd,bspd->bsd', pi, self.log_sigma.exp(), eps)

    @property
    def dims(self) -> int:
        """D, the dimensions of the target."""
        return self.mu.shape[1]

    def sample(self, pi: torch.Tensor, draws: int, uniforms: torch.Tensor) -> torch.Tensor:
        """(N, ..., D) means of `draws` gated draws sum_k b_k (mu_k + sigma_k eps_k), for N
        hypotheses, from mode scores pi (..., P) and uniforms (N, ..., P + D) in [0, 1).

        Summed over the draws, mode k is on c_k ~ Binomial(draws, pi_k) times and contributes
        c_k mu_k plus c_k independent N(0, sigma_k^2) terms; all the modes' noise together is one
        normal of variance sum_k c_k sigma_k^2 per dimension. That is exactly the distribution of
        the draws one by one, from P + D numbers instead of draws x P x (1 + D): c_k from the
        binomial's inverse CDF (computed once for all hypotheses, _gate_counts), the noise from
        the normal quantile function (from_counts).
        """
        modes = pi.shape[-1]
        return self.from_counts(_gate_counts(pi, draws, uniforms[..., :modes]), uniforms[..., modes:], draws)

    def from_counts(self, count: torch.Tensor, noise: torch.Tensor, draws: int) -> torch.Tensor:
        """(N, ..., D) the mean of `draws` gated draws whose modes were on `count` (N, ..., P)
        times, with the summed noise from uniforms (N, ..., D) (see sample).
        """
        count = count.to(noise.dtype)
        spread = (count @ self.log_sigma.exp().square()).sqrt()
        z = torch.special.ndtri(noise.clamp(min=_SMALLEST_UNIFORM))
        return (count @ self.mu + spread * z) / draws


# torch.rand can return exactly 0, whose normal quantile is -inf; clamping there moves a 1e-8
# tail and nothing else.
_SMALLEST_UNIFORM = 1e-8


# Counts below this are read from a head of the CDF, which is all most modes need: a mode of
# score 0.03 reaches 12 of 100 draws with probability 5e-5 (the shipped model's sampled proposals
# have a median mode score under 0.01).
_HEAD_TERMS = 12


def _power(x: torch.Tensor, exponent: int) -> torch.Tensor:
    """The power x ** exponent by square and multiply: a fixed chain of products, exact at 0 and 1."""
    out, square = torch.ones_like(x), x
    while exponent:
        if exponent & 1:
            out = out * square
        square, exponent = square * square, exponent >> 1
    return out


def _binomial_cdf(p: torch.Tensor, trials: int, terms: int | None = None) -> torch.Tensor:
    """(..., terms) P(c <= j) for j = 0 .. terms - 1 of c ~ Binomial(trials, p), in p's dtype;
    all of j = 0 .. trials - 1 by default.

    Each term C(trials, j) p^j (1 - p)^(trials - j) is a product of powers, no logarithms or
    divisions, so p = 0 and p = 1 (a saturated sigmoid) are exact. The powers of 1 - p below
    _HEAD_TERMS come from one fixed chain of products whatever `terms` is, and the sum runs in
    order, so the first k values are the same floats for every terms >= k (which _gate_counts
    relies on). In float32 terms below 1e-38 underflow to 0 and the sum rounds: the CDF is within
    5e-6 of float64's at 100 trials (test_model).
    """
    terms = trials if terms is None else terms
    head = min(_HEAD_TERMS, trials)
    p = p[..., None]
    q = 1.0 - p
    ones = torch.ones_like(p)
    p_power = torch.cat([ones, p.expand(*p.shape[:-1], terms - 1).cumprod(-1)], -1)  # p^j
    # (1 - p)^(trials - j): below the head's end as (1 - p)^(trials - head + 1) (1 - p)^(head - 1 - j).
    q_power = [_power(q, trials - head + 1)
               * torch.cat([ones, q.expand(*q.shape[:-1], head - 1).cumprod(-1)], -1).flip(-1)]
    if terms > head:
        q_power.append(q.expand(*q.shape[:-1], trials - head).cumprod(-1).flip(-1))
    comb = torch.tensor([math.comb(trials, j) for j in range(terms)], dtype=p.dtype, device=p.device)
    return (comb * p_power * torch.cat(q_power, -1)[..., :terms]).cumsum(-1)  # contiguous, for searchsorted


def _gate_counts(pi: torch.Tensor, draws: int, gate: torch.Tensor) -> torch.Tensor:
    """(N, ..., P) int64 counts c ~ Binomial(draws, pi) from gate uniforms (N, ..., P): c > j
    exactly when u >= P(c <= j), so c is the number of CDF values at or below u, a binary search
    in the one CDF of each proposal's mode that all N hypotheses share.

    Only the CDF's first _HEAD_TERMS values are computed for every mode; a mode one of whose
    gates lies beyond them gets the whole CDF. The head's values are the whole CDF's own first
    values (_binomial_cdf), so a count never depends on which path its mode took.
    """
    n = gate.shape[0]
    flat = pi.reshape(-1)
    gates = gate.movedim(0, -1).reshape(-1, n).contiguous()
    head = min(_HEAD_TERMS, draws)
    count = torch.searchsorted(_binomial_cdf(flat, draws, head), gates, right=True)
    if head < draws:  # else the head is the whole CDF, and a count of `head` is all the draws
        beyond = torch.nonzero((count == head).any(-1))[:, 0]
        count[beyond] = torch.searchsorted(_binomial_cdf(flat[beyond], draws), gates[beyond], right=True)
    return count.view(*pi.shape, n).movedim(-1, 0)


def _initial_centre_modes(modes: int) -> torch.Tensor:
    """Offsets on a 0.1 m sphere (polar x azimuth grid, 8 x 16 at least), spread out by FPS
    (from index 0, so every model starts alike; the official code starts at a random point).
    """
    polar = max(8, math.ceil(math.sqrt(modes / 2)))
    theta = (torch.arange(polar, dtype=torch.float64) + 0.5) * math.pi / polar
    phi = torch.arange(2 * polar, dtype=torch.float64) * math.pi / polar
    theta, phi = torch.meshgrid(theta, phi, indexing='ij')
    grid = 0.1 * torch.stack([theta.sin() * phi.cos(), theta.sin() * phi.sin(), theta.cos()], -1)
    grid = grid.reshape(1, -1, 3)
    return grid[0, furthest_point_sample(grid, modes)[0]]


def _initial_size_modes(modes: int) -> torch.Tensor:
    """Log sizes on a grid of 0.05 .. 3 m per axis (5^3 at least), spread out by FPS."""
    n = max(5, math.ceil(modes ** (1 / 3)))
    axis = torch.linspace(0.05, 3.0, n, dtype=torch.float64).log()
    grid = torch.cartesian_prod(axis, axis, axis).reshape(1, -1, 3)
    return grid[0, furthest_point_sample(grid, modes)[0]]


def _initial_heading_modes(modes: int) -> torch.Tensor:
    """(sin, cos) of `modes` yaws evenly spaced from -pi."""
    yaw = -math.pi + 2.0 * math.pi * torch.arange(modes, dtype=torch.float64) / modes
    return torch.stack([yaw.sin(), yaw.cos()], -1)


@dataclass(eq=False)
class Encoding:
    """Everything deterministic about one batch, from the joints up to the mode scores.

    Shapes: B batch, T frames, M seeds, S proposals, P modes, J = 22 joints.
    """

    root: torch.Tensor  # (B, T, 3) root (pelvis) trajectory, for decoding's far-box test
    seed_index: torch.Tensor  # (B, M) frame of each seed
    seed_skeleton: torch.Tensor  # (B, M, J, 3) joints at the seed frames, for vote targets
    vote_xyz: torch.Tensor  # (B, M, 3)
    proposal_index: torch.Tensor  # (B, S) vote picked by FPS for each proposal, in pick order
    proposal_xyz: torch.Tensor  # (B, S, 3) cluster centres: centroids of the votes in each ball
    center_scores: torch.Tensor  # (B, S, P) mode scores of the centre-offset decoder
    size_scores: torch.Tensor  # (B, S, P) of the log-size decoder
    heading_scores: torch.Tensor  # (B, S, P) of the (sin, cos) yaw decoder
    objectness_logits: torch.Tensor  # (B, S, 2) [not an object, object]
    class_logits: torch.Tensor  # (B, S, 17) in p2r_ros.core.classes order


@dataclass(eq=False)
class BoxOutputs:
    """One layout hypothesis for a batch: regression outputs and scores per proposal slot."""

    center: torch.Tensor  # (B, S, 3) absolute box centre (cluster centre + offset)
    log_size: torch.Tensor  # (B, S, 3) log of (length, width, height)
    heading: torch.Tensor  # (B, S, 2) (sin yaw, cos yaw), not normalised
    objectness_logits: torch.Tensor  # (B, S, 2)
    class_logits: torch.Tensor  # (B, S, 17)
    labels: torch.Tensor  # (B, S) int64: argmax class, or the sampled one for a hypothesis

    @classmethod
    def concat(cls, outputs: list['BoxOutputs']) -> 'BoxOutputs':
        """Outputs stacked along the batch axis (e.g. the hypotheses of one window, to decode at once)."""
        return cls(**{f.name: torch.cat([getattr(o, f.name) for o in outputs]) for f in fields(cls)})


class P2RNet(nn.Module):
    """The network. `forward` is for training and validation; inference uses encode + decode_*."""

    def __init__(self, config: P2RNetConfig) -> None:
        """Build every module at the sizes of `config`."""
        super().__init__()
        if not isinstance(config, P2RNetConfig):
            raise ValueError(f'config must be a P2RNetConfig, got {type(config).__name__}')
        self.config = c = config
        self.register_buffer(
            'adjacency', torch.from_numpy(spatial_partitions(c.max_hop)).float(), persistent=False)
        d1, cg, d2, h = c.pose_channels, c.gcn_channels, c.frame_channels, c.head_channels
        # Relative position encoder: f2 on hip-relative joints, f1 on root displacements.
        self.pose_embed = _mlp([3, d1, d1, d1])
        self.motion_embed = _mlp([3, d1, d1, d1])
        offsets = torch.arange(c.temporal_neighbours) - c.temporal_neighbours // 2
        self.register_buffer('neighbour_offsets', offsets, persistent=False)
        # Spatio-temporal pose encoder.
        self.blocks = nn.ModuleList(
            GraphTemporalBlock(d1 if i == 0 else cg, cg, c.num_partitions, c.temporal_kernel,
                               residual=i > 0)
            for i in range(c.gcn_blocks))
        self.frame_embed = nn.Linear(NUM_JOINTS * cg, d2)
        # Voting: shared trunk, then 3 offset channels and d2 residual feature channels.
        self.vote = _mlp([d2, d2, d2, 3 + d2])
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
        # Heads.
        self.objectness_class = _mlp([d2, h, h, 2 + NUM_CLASSES])
        self.center = MixtureDecoder(d2, h, c.num_modes, _initial_centre_modes(c.num_modes))
        self.size = MixtureDecoder(d2, h, c.num_modes, _initial_size_modes(c.num_modes))
        self.heading = MixtureDecoder(d2, h, c.num_modes, _initial_heading_modes(c.num_modes))

    def _check_input(self, joints: torch.Tensor, mask: torch.Tensor | None) -> None:
        """Reject malformed input with a message that names the problem."""
        shape = (self.config.num_frames, NUM_JOINTS, 3)
        if not isinstance(joints, torch.Tensor) or joints.ndim != 4 \
                or tuple(joints.shape[1:]) != shape:
            raise ValueError(f'joints must be a tensor of shape (B, {", ".join(map(str, shape))})'
                             f', got {tuple(getattr(joints, "shape", ()))}')
        if not torch.isfinite(joints).all():
            raise ValueError('joints contain NaN or infinite values; fill missing joints and '
                             'pass them as False in mask')
        if mask is not None and (not isinstance(mask, torch.Tensor) or mask.dtype != torch.bool
                                 or mask.shape != joints.shape[:3]):
            raise ValueError(f'mask must be a bool tensor of shape {tuple(joints.shape[:3])}, '
                             f'got {getattr(mask, "dtype", type(mask))} '
                             f'{tuple(getattr(mask, "shape", ()))}')

    def _frame_features(self, joints: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """(B, T, J, 3) joints -> (B, T, d2) per-frame pose features."""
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

    def encode(self, joints: torch.Tensor, mask: torch.Tensor | None = None) -> Encoding:
        """Run everything up to the mode scores, once per batch of windows.

        joints: (B, num_frames, 22, 3) canonical SMPL-22 in REP 103 metres, the floor at z = 0
        and the window near the origin; missing joints already filled (e.g. with the parent's
        position) and marked False in mask (B, num_frames, 22), whose features are then zeroed.
        """
        c = self.config
        self._check_input(joints, mask)
        joints = joints.to(self.adjacency.dtype)
        root = joints[:, :, ROOT]
        features = self._frame_features(joints, mask)
        with torch.no_grad():
            seeds = sample_seeds(root, c.num_seeds, c.seed_time_share, c.seed_min_path)
        seed_features = _gather(features, seeds)  # (B, M, d2)
        vote = self.vote(seed_features)
        vote_xyz = _gather(root, seeds) + vote[..., :3]
        vote_features = F.normalize(seed_features + vote[..., 3:], dim=-1)
        with torch.no_grad():
            picks = furthest_point_sample(vote_xyz, c.num_proposals)
            inside = _in_ball(vote_xyz, _gather(vote_xyz, picks), c.cluster_radius)  # ball_query's rule
            groups = _first_hits(inside, c.cluster_size)
        # A cluster's centre is the centroid of its ball's votes, not the one vote FPS picked:
        # each vote is a noisy guess at the same object centre, and the mean of the guesses is
        # a better one. With the weights trained on the picked vote, this alone raised validation
        # mAP@0.5 from 12.6 to 18.7 (docs/RESULTS.md). The box losses reach the votes through it.
        centres = _centroids(vote_xyz, inside)
        # The first Linear acts per vote, so it runs on the M votes before the S x n gather
        # (4x fewer rows in the small preset) instead of on every grouped copy.
        first, *rest = self.aggregate
        grouped = _gather(first(vote_features), groups)  # (B, S, n, d2)
        for layer in rest:
            grouped = layer(grouped)
        proposal = grouped.amax(dim=2)  # (B, S, d2)
        if self.scene is not None:
            proposal = proposal + self.scene(features.amax(dim=1))[:, None]
        heads = self.objectness_class(proposal)
        return Encoding(
            root=root, seed_index=seeds, seed_skeleton=_gather(joints, seeds),
            vote_xyz=vote_xyz, proposal_index=picks, proposal_xyz=centres,
            center_scores=self.center.mode_scores(proposal),
            size_scores=self.size.mode_scores(proposal),
            heading_scores=self.heading.mode_scores(proposal),
            objectness_logits=heads[..., :2], class_logits=heads[..., 2:])

    def _boxes(self, enc: Encoding, offset: torch.Tensor, log_size: torch.Tensor,
               heading: torch.Tensor, labels: torch.Tensor) -> BoxOutputs:
        return BoxOutputs(center=enc.proposal_xyz + offset, log_size=log_size, heading=heading,
                          objectness_logits=enc.objectness_logits,
                          class_logits=enc.class_logits, labels=labels)

    def decode_ml(self, enc: Encoding) -> BoxOutputs:
        """The maximum-likelihood layout: mode means weighted by their scores, argmax class."""
        return self._boxes(enc, self.center.ml(enc.center_scores), self.size.ml(enc.size_scores),
                           self.heading.ml(enc.heading_scores), enc.class_logits.argmax(-1))

    def decode_train(self, enc: Encoding, generator: torch.Generator | None = None) -> BoxOutputs:
        """The stochastic draw the regression losses train on (which also shrinks sigma)."""
        return self._boxes(enc, self.center.train_draw(enc.center_scores, generator),
                           self.size.train_draw(enc.size_scores, generator),
                           self.heading.train_draw(enc.heading_scores, generator),
                           enc.class_logits.argmax(-1))

    def decode_samples(self, enc: Encoding, n: int, generator: torch.Generator | int,
                       proposals: torch.Tensor | None = None) -> list[BoxOutputs]:
        """Draw n layout hypotheses from one encoding: classes from the softmax, boxes from the
        gated mixtures (each the mean of num_draws draws).

        generator: a torch.Generator or an integer seed. All n are drawn at once from one block of
        uniform numbers, whose row i belongs to hypothesis i: the first k of n are the k a call
        with n = k returns.
        proposals: an optional (B, S) bool mask of the proposals whose boxes are wanted (those that
        can pass the objectness threshold); the others get NaN boxes. The uniform block is the
        same either way, so a wanted proposal's boxes do not depend on the mask.
        """
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise ValueError(f'n must be a positive integer, got {n!r}')
        if isinstance(generator, int) and not isinstance(generator, bool):
            generator = torch.Generator(device=enc.root.device).manual_seed(generator)
        if not isinstance(generator, torch.Generator):
            raise ValueError(f'generator must be a torch.Generator or an int seed, got '
                             f'{type(generator).__name__}')
        decoders = (self.center, self.size, self.heading)
        scores = (enc.center_scores, enc.size_scores, enc.heading_scores)
        b, s, p = enc.center_scores.shape
        if proposals is not None and (not isinstance(proposals, torch.Tensor)
                                      or proposals.dtype != torch.bool or proposals.shape != (b, s)):
            raise ValueError(f'proposals must be a bool tensor of shape ({b}, {s}), got '
                             f'{getattr(proposals, "dtype", type(proposals))} '
                             f'{tuple(getattr(proposals, "shape", ()))}')
        widths = [p + d.dims for d in decoders]
        # One block of uniforms, hypothesis-major: hypothesis i reads row i whatever n is, so the
        # first k of n hypotheses are the k that n = k gives.
        uniforms = torch.rand((n, b, s, 1 + sum(widths)), generator=generator, device=enc.root.device,
                              dtype=enc.center_scores.dtype)
        with torch.no_grad():
            cumulative = enc.class_logits.softmax(-1).cumsum(-1)  # (B, S, C)
            labels = torch.searchsorted(cumulative.expand(n, -1, -1, -1).contiguous(),
                                        uniforms[..., :1].contiguous(), right=True)[..., 0]
            labels = labels.clamp(max=cumulative.shape[-1] - 1)  # a rounding shortfall of the last sum
            parts = uniforms[..., 1:].split(widths, dim=-1)
            if proposals is not None:
                scores = tuple(pi[proposals] for pi in scores)
                parts = tuple(part[:, proposals] for part in parts)
            # The gate counts of all three decoders in one pass: counts are per mode and gate.
            draws = self.config.num_draws
            counts = _gate_counts(torch.cat(scores, -1), draws,
                                  torch.cat([part[..., :p] for part in parts], -1)).split(p, -1)
            center, size, heading = (
                self._wanted(decoder.from_counts(count, part[..., p:], draws), proposals, b, s)
                for decoder, count, part in zip(decoders, counts, parts, strict=True))
        return [self._boxes(enc, center[i], size[i], heading[i], labels[i]) for i in range(n)]

    @staticmethod
    def _wanted(values: torch.Tensor, proposals: torch.Tensor | None, b: int, s: int) -> torch.Tensor:
        """(N, B, S, D) from the wanted proposals' (N, W, D), NaN elsewhere (all wanted: as is)."""
        if proposals is None:
            return values
        out = values.new_full((values.shape[0], b, s, values.shape[-1]), math.nan)
        out[:, proposals] = values
        return out

    def forward(self, joints: torch.Tensor,
                mask: torch.Tensor | None = None) -> tuple[Encoding, BoxOutputs]:
        """Encoding plus the training draw in train mode, the deterministic layout in eval mode
        (so that validation losses do not wobble with the draw).
        """
        enc = self.encode(joints, mask)
        return enc, self.decode_train(enc) if self.training else self.decode_ml(enc)


class _ChannelShift(nn.Module):
    """Adds a per-channel constant over the last axis: what is left of a folded BatchNorm whose
    scale went into a layer before a non-channel mixing (the skeleton adjacency).
    """

    def __init__(self, shift: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer('shift', shift.detach().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., C) + shift."""
        return x + self.shift


def _fold_sequential(sequence: nn.Sequential) -> nn.Sequential:
    layers, folded = list(sequence), []
    while layers:
        layer = layers.pop(0)
        if isinstance(layer, nn.Linear) and layers and isinstance(layers[0], _FlatBatchNorm):
            layer = fuse_linear_bn_eval(layer, layers.pop(0))
        folded.append(layer)
    return nn.Sequential(*folded)


def fold_batch_norms(model: P2RNet) -> P2RNet:
    """An inference copy of the network with every BatchNorm folded into the layer before it.

    In eval mode a BatchNorm is a fixed per-channel scale and shift, so a Linear followed by one
    is a Linear with scaled weights and a bias. In a GraphTemporalBlock the first BatchNorm comes
    after the adjacency product, which mixes joints but not channels: its scale folds into the
    graph Linear, its shift stays as a _ChannelShift. The encoder then runs about 12 % faster on
    one core with outputs equal to about 1e-5 (test_model). The copy is for inference only: its
    parameters are not a checkpoint of the original's layout.
    """
    folded = copy.deepcopy(model).eval()
    with torch.no_grad():
        for module in list(folded.modules()):
            for name, child in list(module.named_children()):
                if isinstance(child, nn.Sequential):
                    setattr(module, name, _fold_sequential(child))
            if isinstance(module, GraphTemporalBlock):
                module.temporal = fuse_linear_bn_eval(module.temporal, module.post_temporal)
                module.post_temporal = nn.Identity()
                norm = module.pre_temporal[0]
                scale = norm.weight / torch.sqrt(norm.running_var + norm.eps)
                graph = module.graph.weight.view(module.partitions, -1, module.graph.in_features)
                graph.mul_(scale[None, :, None])  # output features are ordered (partition, channel)
                module.pre_temporal = nn.Sequential(_ChannelShift(norm.bias - norm.running_mean * scale),
                                                    *list(module.pre_temporal)[1:])
    return folded


def count_parameters(model: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
