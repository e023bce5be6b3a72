"""The box decoders of P2R-Net: one probabilistic mixture per regression target of a proposal.

A box is ambiguous given only the motion (a person sat on something of some width), so each
target (centre offset, log size, (sin, cos) yaw) is a mixture of P global Gaussian modes, gated
per proposal by mode scores: the scores are the deterministic part, computed once per window,
and the maximum-likelihood box, the training draw and any number of sampled hypotheses all read
them, so n hypotheses cost n cheap draws on one encoding.

Departs from the official code (docs/DEPARTURES.md):
- the mode scores start at pi = 1/P (the last bias at logit(1/P)), not 1/2: the scores then sum
  to ~1, so an untrained decoder outputs about the mean of its modes (a plausible box) instead
  of the sum of P/2 of them (log sizes of -10 and less), and the training draw's initial noise
  has a std of ~sigma / sqrt(P) instead of ~sigma sqrt(P) / 2 (3.5 at P = 50): that noise shook
  the votes off the objects through the centre loss. Overfitting 4 hand-made sequences
  (test/model/test_p2rnet.py, lr 3e-3, two seeds), with pi = 1/2 37 and 88 of the first 150
  steps had no positive proposal and the loss averaged 21-27 over steps 100-125 (from ~300);
  with 1/P every step had positives and the loss averaged 1.0-1.1 (from 11-13);
- a sampled hypothesis averages num_draws gated draws, a number from the preset, and all the
  hypotheses of a call come from one explicitly seeded block of uniforms.
"""

import math

import torch
from torch import nn

from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.layers import mlp
from p2r_ros.model.points import furthest_point_sample

# torch.rand can return exactly 0, whose normal quantile is -inf; clamping there moves a 1e-8
# tail and nothing else.
_SMALLEST_UNIFORM = 1e-8


# Counts below this are read from a head of the CDF, which is all most modes need: a mode of
# score 0.03 reaches 12 of 100 draws with probability 5e-5 (the shipped model's sampled proposals
# have a median mode score under 0.01).
_HEAD_TERMS = 12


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
        self.scores = mlp([c_in, hidden, hidden, hidden, modes])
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
    5e-6 of float64's at 100 trials (test_mixture).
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


class BoxDecoders(nn.Module):
    """The box decoder stage, mixed into P2RNet: its decoders are the network's own `center`,
    `size` and `heading`.
    """

    config: P2RNetConfig
    center: MixtureDecoder  # box centre minus proposal centre
    size: MixtureDecoder  # log of (length, width, height)
    heading: MixtureDecoder  # (sin yaw, cos yaw)

    def build_box_decoders(self, c: P2RNetConfig) -> None:
        """Add the three decoders, their modes spread over plausible boxes."""
        d2, h, p = c.frame_channels, c.head_channels, c.num_modes
        self.center = MixtureDecoder(d2, h, p, _initial_centre_modes(p))
        self.size = MixtureDecoder(d2, h, p, _initial_size_modes(p))
        self.heading = MixtureDecoder(d2, h, p, _initial_heading_modes(p))

    @property
    def box_decoders(self) -> tuple[MixtureDecoder, MixtureDecoder, MixtureDecoder]:
        """The centre, size and heading decoders, in the order of every tuple of their outputs."""
        return self.center, self.size, self.heading

    @property
    def box_uniforms(self) -> int:
        """Uniform numbers one sampled box takes: P gates and D noise terms per decoder."""
        return sum(self.config.num_modes + d.dims for d in self.box_decoders)

    def sampled_boxes(self, scores: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
                      uniforms: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(N, ..., D) centre offsets, log sizes and headings of N hypotheses, each the mean of
        config.num_draws gated draws (MixtureDecoder.sample), from the decoders' mode scores
        (..., P) and uniforms (N, ..., box_uniforms).

        The gate counts of all three decoders come from one binomial search.
        """
        draws, p = self.config.num_draws, scores[0].shape[-1]
        parts = uniforms.split([p + d.dims for d in self.box_decoders], dim=-1)
        counts = _gate_counts(torch.cat(scores, -1), draws,
                              torch.cat([part[..., :p] for part in parts], -1)).split(p, -1)
        center, size, heading = (
            decoder.from_counts(count, part[..., p:], draws)
            for decoder, count, part in zip(self.box_decoders, counts, parts, strict=True))
        return center, size, heading
