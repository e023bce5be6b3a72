"""The layers every stage of P2R-Net is built from, channels-last, and how their BatchNorms fold.

Every tensor is channels-last, (..., C), so that every layer is a matrix product over the last
axis with no transposes: on one CPU core that makes the graph convolution about 5x faster than
the channels-first 1x1 convolution and einsum of the reference layout (0.8 vs 4.4 ms per block
of the small preset, measured).
"""

import torch
from torch import nn
from torch.nn.utils.fusion import fuse_linear_bn_eval


class FlatBatchNorm(nn.BatchNorm1d):
    """BatchNorm over the last axis of (..., C), statistics pooled over all leading axes."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """Normalise (..., C) per channel."""
        return super().forward(x.reshape(-1, x.shape[-1])).view(x.shape)


def mlp(widths: list[int]) -> nn.Sequential:
    """Shared MLP over the last axis: Linear (no bias) + BN + ReLU, then a biased Linear."""
    layers: list[nn.Module] = []
    for c_in, c_out in zip(widths[:-2], widths[1:-1], strict=True):
        layers += [nn.Linear(c_in, c_out, bias=False), FlatBatchNorm(c_out), nn.ReLU()]
    layers.append(nn.Linear(widths[-2], widths[-1]))
    return nn.Sequential(*layers)


class ChannelShift(nn.Module):
    """Adds a per-channel constant over the last axis: what is left of a folded BatchNorm whose
    scale went into a layer before a non-channel mixing (the skeleton adjacency).
    """

    def __init__(self, shift: torch.Tensor) -> None:
        super().__init__()
        self.register_buffer('shift', shift.detach().clone())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(..., C) + shift."""
        return x + self.shift


def fold_sequential(sequence: nn.Sequential) -> nn.Sequential:
    """The same layers in eval mode with every Linear + FlatBatchNorm pair fused into one Linear."""
    layers, folded = list(sequence), []
    while layers:
        layer = layers.pop(0)
        if isinstance(layer, nn.Linear) and layers and isinstance(layers[0], FlatBatchNorm):
            layer = fuse_linear_bn_eval(layer, layers.pop(0))
        folded.append(layer)
    return nn.Sequential(*folded)
