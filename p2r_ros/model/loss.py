"""Training targets and losses of P2R-Net, computed on the fly from padded ground-truth boxes.

Ground truth arrives as boxes (B, K, 7) in p2r_ros.core.geometry rows, labels (B, K) into
p2r_ros.core.classes and a bool mask (B, K) of the real rows; padded rows may hold anything, even NaN,
and are replaced by a harmless unit box before any arithmetic, so that neither their values nor
their gradients can reach a loss. The terms follow VoteNet / the official code with its bug fixed
that let zero-padded "boxes" at the origin match predicted centres (docs/DEPARTURES.md).
"""

from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar

import torch
import torch.nn.functional as F  # noqa: N812 (the usual spelling)

from p2r_ros.core.classes import NUM_CLASSES
from p2r_ros.model.config import PresetSection
from p2r_ros.model.p2rnet import BoxOutputs, Encoding

LOSS_TERMS: tuple[str, ...] = ('vote', 'objectness', 'center', 'size', 'heading', 'class',
                               'interaction')
# Logged beside the terms, never trained on (detached).
DIAGNOSTICS: tuple[str, ...] = ('positive_ratio', 'negative_ratio', 'objectness_accuracy')
_PADDING_BOX = (0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 0.0)


@dataclass(frozen=True)
class LossConfig(PresetSection):
    """Loss weights and the distances that make targets (metres)."""

    SECTION: ClassVar[str] = 'loss'

    vote_weight: float
    objectness_weight: float
    center_weight: float
    size_weight: float
    heading_weight: float
    class_weight: float
    interaction_weight: float  # per-frame interaction head (model.interaction_head)
    vote_distance: float  # t_d: a seed votes only for objects this close to its skeleton
    near_threshold: float  # proposal within this of a GT centre: positive
    far_threshold: float  # beyond this: negative; in between: ignored
    negative_weight: float  # objectness cross-entropy class weights
    positive_weight: float
    interaction_votes: bool  # seeds in an interaction vote for its object (vote_targets)
    class_balance: float  # exponent of the classification weights (class_weights), 0: none

    def __post_init__(self) -> None:
        """Reject negative weights and thresholds out of order, naming the field."""
        for name in ('vote_weight', 'objectness_weight', 'center_weight', 'size_weight',
                     'heading_weight', 'class_weight', 'interaction_weight', 'negative_weight',
                     'positive_weight', 'class_balance'):
            if getattr(self, name) < 0.0:
                raise ValueError(f'LossConfig.{name} must be >= 0, got {getattr(self, name)}')
        if self.vote_distance <= 0.0:
            raise ValueError(f'vote_distance must be positive, got {self.vote_distance}')
        if not 0.0 < self.near_threshold <= self.far_threshold:
            raise ValueError(f'need 0 < near_threshold <= far_threshold, got '
                             f'{self.near_threshold} and {self.far_threshold}')

    def weight(self, term: str) -> float:
        """Weight of one of LOSS_TERMS in the total."""
        if term not in LOSS_TERMS:
            raise ValueError(f'unknown loss term {term!r}; known: {", ".join(LOSS_TERMS)}')
        return getattr(self, f'{term}_weight')


def check_targets(boxes: torch.Tensor, labels: torch.Tensor,
                  mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Validated (boxes, labels, mask) with every padded row replaced by a unit box of class 0.

    Zero GT columns (K = 0) get one padded column, so that reductions over K are never empty.
    """
    if not isinstance(boxes, torch.Tensor) or boxes.ndim != 3 or boxes.shape[-1] != 7:
        raise ValueError(f'gt boxes must be a tensor of shape (B, K, 7), got '
                         f'{tuple(getattr(boxes, "shape", ()))}')
    b, k = boxes.shape[:2]
    if not isinstance(mask, torch.Tensor) or mask.dtype != torch.bool or mask.shape != (b, k):
        raise ValueError(f'gt mask must be a bool tensor of shape ({b}, {k}), got '
                         f'{getattr(mask, "dtype", type(mask))} '
                         f'{tuple(getattr(mask, "shape", ()))}')
    if not isinstance(labels, torch.Tensor) or labels.shape != (b, k) \
            or labels.dtype.is_floating_point or labels.dtype == torch.bool:
        raise ValueError(f'gt labels must be an integer tensor of shape ({b}, {k}), got '
                         f'{getattr(labels, "dtype", type(labels))} '
                         f'{tuple(getattr(labels, "shape", ()))}')
    real = boxes[mask]
    if not torch.isfinite(real).all():
        raise ValueError('gt boxes contain NaN or infinite values in unpadded rows')
    if (real[:, 3:6] <= 0).any():
        raise ValueError('gt boxes have non-positive sizes in unpadded rows')
    real_labels = labels[mask]
    if ((real_labels < 0) | (real_labels >= NUM_CLASSES)).any():
        raise ValueError(f'gt labels must be class ids in [0, {NUM_CLASSES}) in unpadded rows')
    if k == 0:
        boxes, labels = boxes.new_zeros(b, 1, 7), labels.new_zeros(b, 1)
        mask = mask.new_zeros(b, 1)
    pad = torch.tensor(_PADDING_BOX, dtype=boxes.dtype, device=boxes.device)
    boxes = torch.where(mask[..., None], boxes, pad)
    labels = torch.where(mask, labels, 0).long()
    return boxes, labels, mask


def point_box_distance(points: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
    """(B, ..., K) Euclidean distance from points (B, ..., 3) to solid boxes (B, K, 7), 0 inside.

    The torch twin of p2r_ros.core.geometry.distance_to_boxes, batched for the vote targets.
    """
    b, k = boxes.shape[:2]
    shape = (b, *[1] * (points.ndim - 2), k)
    d = points[..., None, :] - boxes[:, :, :3].view(*shape, 3)
    yaw = boxes[:, :, 6].view(shape)
    cos, sin = yaw.cos(), yaw.sin()
    local = torch.stack([d[..., 0] * cos + d[..., 1] * sin,
                         -d[..., 0] * sin + d[..., 1] * cos, d[..., 2]], dim=-1)
    outside = (local.abs() - boxes[:, :, 3:6].view(*shape, 3) / 2.0).clamp(min=0.0)
    return outside.norm(dim=-1)


def vote_targets(seed_skeleton: torch.Tensor, boxes: torch.Tensor, mask: torch.Tensor,
                 max_distance: float, seed_interaction: torch.Tensor | None = None,
                 ) -> tuple[torch.Tensor, torch.Tensor]:
    """Each seed's vote target; (targets (B, M, 3), has_target (B, M) bool).

    A seed whose frame is part of an interaction (seed_interaction (B, M): a real GT row, -1 for
    none) votes for that object. Any other seed votes for the nearest real box within
    max_distance of its skeleton. Nearness is the distance from the skeleton (its closest joint)
    to the solid box, so a hand on a cabinet or a body on a sofa counts as touching whatever the
    box size; but it also hands a microwave's or a faucet's seeds to the counter they stand on,
    which is what the interaction label corrects.
    """
    distance = point_box_distance(seed_skeleton, boxes).amin(dim=2)  # (B, M, K)
    distance = distance.masked_fill(~mask[:, None], torch.inf)
    nearest, index = distance.min(dim=-1)
    has_target = nearest <= max_distance
    if seed_interaction is not None:
        interacting = seed_interaction >= 0
        index = torch.where(interacting, seed_interaction, index)
        has_target = has_target | interacting
    centres = boxes[:, :, :3].gather(1, index[..., None].expand(-1, -1, 3))
    return centres, has_target


def assign_proposals(proposal_xyz: torch.Tensor, centres: torch.Tensor, mask: torch.Tensor,
                     near: float, far: float) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Nearest real GT of each cluster centre; (assignment (B, S), positive, negative) with
    positive closer than `near` and negative further than `far` (a sample with no GT: all
    negative).
    """
    d2 = (proposal_xyz[:, :, None] - centres[:, None]).square().sum(-1)
    d2 = d2.masked_fill(~mask[:, None], torch.inf)
    nearest, assignment = d2.min(dim=-1)
    distance = nearest.sqrt()
    return assignment, distance < near, distance > far


def _masked_mean(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of values where mask, 0 when the mask is empty; masked-out infinities never leak."""
    total = torch.where(mask, values, values.new_zeros(())).sum()
    return total / mask.sum().clamp(min=1)


def _huber(error: torch.Tensor) -> torch.Tensor:
    """Huber (delta 1) averaged over the last axis."""
    return F.huber_loss(error, torch.zeros_like(error), reduction='none', delta=1.0).mean(-1)


def class_weights(target_counts: Sequence[int], balance: float) -> torch.Tensor:
    """(NUM_CLASSES,) classification weights from the training set's targets per class.

    Weight (count / mean count) ** -balance, scaled so that the average weight over the training
    targets is 1: the loss keeps its size, and a rare class (a fridge, 10x rarer than a cabinet)
    counts more. balance 0 gives all ones, the plain cross-entropy.
    """
    counts = torch.as_tensor(target_counts, dtype=torch.float64)
    if counts.shape != (NUM_CLASSES,) or (counts < 0).any() or counts.sum() <= 0:
        raise ValueError(f'need {NUM_CLASSES} non-negative target counts with a positive sum, '
                         f'got {counts.tolist()}')
    if balance < 0:
        raise ValueError(f'class balance must be >= 0, got {balance}')
    weights = (counts.clamp(min=1.0) / counts.mean()) ** -balance
    return (weights * counts.sum() / (weights * counts).sum()).float()


def compute_loss(enc: Encoding, out: BoxOutputs, gt_boxes: torch.Tensor,
                 gt_labels: torch.Tensor, gt_mask: torch.Tensor, config: LossConfig,
                 interaction: torch.Tensor | None = None,
                 label_weights: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """The weighted P2R-Net loss of one batch: LOSS_TERMS, 'total' and the DIAGNOSTICS.

    interaction (B, T): per input frame, the GT row being interacted with or -1 (make_example's
    'interaction'); with it, those frames' seeds vote for that object (vote_targets).
    label_weights (NUM_CLASSES,): class_weights for the classification term.
    The interaction term is the per-frame binary cross-entropy of Encoding.interaction_logits
    against "this frame uses a ground-truth object" (interaction >= 0); 0 without the head
    (infinite logits) or without interaction labels.

    Every term is a mean over the batch's relevant items (seeds with a target, labelled
    proposals, positives, real GT boxes), 0 when there are none, so a batch without any GT
    trains objectness only and never divides by zero.
    """
    boxes, labels, mask = check_targets(gt_boxes, gt_labels, gt_mask)
    if boxes.shape[0] != enc.vote_xyz.shape[0]:
        raise ValueError(f'gt batch size {boxes.shape[0]} differs from the network batch '
                         f'size {enc.vote_xyz.shape[0]}')
    boxes = boxes.to(enc.vote_xyz.dtype)
    centres = boxes[:, :, :3]

    seed_interaction = None
    if interaction is not None:
        if interaction.shape != enc.root.shape[:2]:
            raise ValueError(f'interaction must have shape {tuple(enc.root.shape[:2])} (B, T), '
                             f'got {tuple(interaction.shape)}')
        seed_interaction = interaction.long().gather(1, enc.seed_index)
        real = mask.gather(1, seed_interaction.clamp(0, mask.shape[1] - 1))
        if ((seed_interaction >= 0) & ((seed_interaction >= mask.shape[1]) | ~real)).any():
            raise ValueError('interaction names a ground-truth row that holds no real box')
    target, has_target = vote_targets(enc.seed_skeleton, boxes, mask, config.vote_distance,
                                      seed_interaction)
    vote = _masked_mean(_huber(enc.vote_xyz - target), has_target)

    assignment, positive, negative = assign_proposals(
        enc.proposal_xyz, centres, mask, config.near_threshold, config.far_threshold)
    labelled = positive | negative
    class_weights = out.objectness_logits.new_tensor(
        [config.negative_weight, config.positive_weight])
    objectness_ce = F.cross_entropy(out.objectness_logits.flatten(0, 1),
                                    positive.flatten().long(), weight=class_weights,
                                    reduction='none').view(positive.shape)
    objectness = _masked_mean(objectness_ce, labelled)

    d2 = (out.center[:, :, None] - centres[:, None]).square().sum(-1)
    d2 = d2.masked_fill(~mask[:, None], torch.inf)
    center = (_masked_mean(d2.amin(dim=2), positive) + _masked_mean(d2.amin(dim=1), mask)) / 2.0

    def assigned(values: torch.Tensor) -> torch.Tensor:
        return values.gather(1, assignment[..., None].expand(-1, -1, values.shape[-1]))

    size = _masked_mean(_huber(out.log_size - assigned(boxes[:, :, 3:6].log())), positive)
    yaw = boxes[:, :, 6:7]
    heading = _masked_mean(_huber(out.heading - assigned(torch.cat([yaw.sin(), yaw.cos()], -1))),
                           positive)
    class_ce = F.cross_entropy(out.class_logits.flatten(0, 1), labels.gather(1, assignment)
                               .flatten(), weight=label_weights, reduction='none').view(positive.shape)
    classification = _masked_mean(class_ce, positive)

    frame_logits = enc.interaction_logits
    if interaction is None or not torch.isfinite(frame_logits).all():
        interacting = frame_logits.new_zeros(())
    else:
        interacting = F.binary_cross_entropy_with_logits(
            frame_logits, (interaction >= 0).to(frame_logits.dtype))
    terms = {'vote': vote, 'objectness': objectness, 'center': center, 'size': size,
             'heading': heading, 'class': classification, 'interaction': interacting}
    result = dict(terms)
    result['total'] = sum(config.weight(name) * value for name, value in terms.items())
    with torch.no_grad():
        count = positive.numel()
        predicted = out.objectness_logits.argmax(-1) == 1
        result['positive_ratio'] = positive.sum() / count
        result['negative_ratio'] = negative.sum() / count
        result['objectness_accuracy'] = _masked_mean((predicted == positive).float(), labelled)
    return result
