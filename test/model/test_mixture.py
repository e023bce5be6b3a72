"""The mixture decoders: the moments of their draws, the binomial gate counts."""

import math

import numpy as np
import pytest
import torch

from p2r_ros.model.mixture import MixtureDecoder, _binomial_cdf, _gate_counts


def _decoder():
    mu = torch.tensor([[1.0, -2.0], [0.5, 0.0], [-1.0, 3.0]])
    dec = MixtureDecoder(4, 4, 3, mu)
    with torch.no_grad():
        dec.log_sigma.copy_(torch.tensor([[0.0, -1.0], [-2.0, 0.5], [0.3, -0.5]]))
    return dec, mu, dec.log_sigma.detach().exp()


def test_sampled_hypotheses_have_the_gated_mixture_moments():
    dec, mu, sigma = _decoder()
    pi = torch.tensor([0.9, 0.2, 0.5])
    n, draws = 40000, 7
    with torch.no_grad():
        uniforms = torch.rand((1, 1, n, 3 + dec.dims), generator=torch.Generator().manual_seed(1))
        y = dec.sample(pi.expand(1, n, 3), draws, uniforms)[0, 0]
    mean = pi @ mu
    # One gated term b (mu + sigma eps) has variance pi (1 - pi) mu^2 + pi sigma^2; a hypothesis
    # averages `draws` independent sums of P such terms.
    var = ((pi * (1 - pi))[:, None] * mu ** 2 + pi[:, None] * sigma ** 2).sum(0) / draws
    np.testing.assert_allclose(y.mean(0), mean, atol=float(5 * (var / n).sqrt().max()))
    np.testing.assert_allclose(y.var(0), var, rtol=0.05)
    with torch.no_grad():
        assert torch.equal(dec.ml(pi[None, None]), mean[None, None])


def test_training_draw_has_the_weighted_mixture_moments():
    dec, mu, sigma = _decoder()
    pi = torch.tensor([0.9, 0.2, 0.5])
    n = 40000
    with torch.no_grad():
        y = dec.train_draw(pi.expand(1, n, 3), torch.Generator().manual_seed(2))[0]
    var = (pi[:, None] ** 2 * sigma ** 2).sum(0)
    np.testing.assert_allclose(y.mean(0), pi @ mu, atol=float(5 * (var / n).sqrt().max()))
    np.testing.assert_allclose(y.var(0), var, rtol=0.05)


@pytest.mark.parametrize('trials, dtype, atol', [(10, torch.float64, 1e-12), (100, torch.float64, 1e-12),
                                                 (10, torch.float32, 1e-6), (100, torch.float32, 5e-6)])
def test_binomial_cdf_matches_the_formula_and_the_edges(trials, dtype, atol):
    p = torch.tensor([0.0, 1e-6, 0.03, 0.5, 0.77, 1 - 1e-6, 1.0], dtype=dtype)
    cdf = _binomial_cdf(p, trials)
    assert cdf.dtype == dtype
    for row, prob in zip(cdf.tolist(), p.tolist(), strict=True):
        want = np.cumsum([math.comb(trials, j) * prob ** j * (1 - prob) ** (trials - j)
                          for j in range(trials + 1)])[:trials]
        np.testing.assert_allclose(row, want, rtol=0, atol=atol)
    assert cdf[0].tolist() == [1.0] * trials and cdf[-1].tolist() == [0.0] * trials


@pytest.mark.parametrize('trials', [1, 5, 12, 13, 100])
def test_binomial_cdf_head_is_the_whole_cdfs_first_values(trials):
    p = torch.cat([torch.tensor([0.0, 1.0, 1e-6, 1 - 1e-6]),
                   torch.rand(200, generator=torch.Generator().manual_seed(0)) ** 3])
    whole = _binomial_cdf(p, trials)
    for terms in sorted({1, min(5, trials), min(12, trials), trials}):
        assert torch.equal(_binomial_cdf(p, trials, terms), whole[:, :terms])


def test_gate_counts_are_the_binary_search_in_the_whole_cdf():
    # Scores from 0 to 1, so that some modes need more than the CDF's head and some do not.
    generator = torch.Generator().manual_seed(4)
    pi = torch.rand(6, 50, generator=generator) ** 4
    pi[0, :3] = torch.tensor([0.0, 1.0, 0.5])
    gate = torch.rand(10, 6, 50, generator=generator)
    counts = _gate_counts(pi, 100, gate)
    want = torch.searchsorted(_binomial_cdf(pi, 100), gate.movedim(0, -1).contiguous(), right=True)
    assert counts.shape == (10, 6, 50) and counts.dtype == torch.int64
    assert torch.equal(counts, want.movedim(-1, 0))
    assert (counts[:, 0, 0] == 0).all() and (counts[:, 0, 1] == 100).all()
    assert counts.max() > 12  # the whole-CDF path ran
    # The first k of n hypotheses' counts are the counts of k hypotheses.
    assert torch.equal(_gate_counts(pi, 100, gate[:2]), counts[:2])
