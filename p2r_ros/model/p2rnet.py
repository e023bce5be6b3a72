"""P2R-Net (Pose2Room, ECCV 2022): the stages wired into one network, and what it outputs.

joints (B, T, 22, 3) -> pose encoder (encoder) -> per-frame features -> seeds along the root path
and their votes (voting) -> vote clusters: proposal features, objectness and class (proposals),
and the evidence of an interaction behind each cluster from a per-frame head (evidence) -> mode
scores of three mixture decoders for centre offset, log size and (sin, cos) yaw (mixture).

The expensive part (everything up to the mode scores) runs once in `encode`; the mixture decoders
then turn the same Encoding into a maximum-likelihood layout (`decode_ml`), the stochastic draw
the losses train on (`decode_train`) or any number of sampled hypotheses (`decode_samples`), so n
hypotheses cost one encoder pass and n cheap draws.

Each stage is a class P2RNet inherits, not a submodule it holds: checkpoints name their tensors
by the layers alone (pose_embed.0.weight, vote.0.weight, center.mu, ...), and a submodule would
put its own name in front of every one of them.

Where this departs from the official code, deliberately (docs/DEPARTURES.md; the stages' own
departures are in their modules): every tensor is float32, and validation (`forward` in eval
mode) uses the deterministic decoder, so that validation losses do not wobble with the draw.
"""

import copy
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields

import torch
from torch import nn

from p2r_ros.core.checks import require_count
from p2r_ros.core.skeleton import FOOT_JOINTS, NUM_JOINTS, ROOT
from p2r_ros.model.config import P2RNetConfig
from p2r_ros.model.encoder import GraphTemporalBlock, PoseEncoder
from p2r_ros.model.evidence import InteractionEvidence
from p2r_ros.model.layers import fold_sequential
from p2r_ros.model.mixture import BoxDecoders
from p2r_ros.model.points import gather
from p2r_ros.model.posture import resting_frames
from p2r_ros.model.proposals import Proposals
from p2r_ros.model.voting import Voting


@dataclass(eq=False)
class Encoding:
    """Everything deterministic about one batch, from the joints up to the mode scores.

    Shapes: B batch, T frames, M seeds, S proposals, P modes, J = 22 joints.
    """

    root: torch.Tensor  # (B, T, 3) root (pelvis) trajectory, for decoding's far-box test
    feet: torch.Tensor  # (B, T, 4, 3) the FOOT_JOINTS, NaN where not seen, for the free path
    resting: torch.Tensor  # (B, T) bool: frames that sit or lie on something long enough, for
                           # decoding's seat evidence (preprocess.resting_model_frames)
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
    interaction_logits: torch.Tensor  # (B, T) per frame: in an interaction (+inf: no head)
    evidence_logits: torch.Tensor  # (B, S) the most likely interaction among a proposal's votes


@dataclass(eq=False)
class BoxOutputs:
    """One layout hypothesis for a batch: regression outputs and scores per proposal slot."""

    center: torch.Tensor  # (B, S, 3) absolute box centre (cluster centre + offset)
    log_size: torch.Tensor  # (B, S, 3) log of (length, width, height)
    heading: torch.Tensor  # (B, S, 2) (sin yaw, cos yaw), not normalised
    objectness_logits: torch.Tensor  # (B, S, 2)
    class_logits: torch.Tensor  # (B, S, 17)
    evidence_logits: torch.Tensor  # (B, S) Encoding.evidence_logits, for the interaction gate
    labels: torch.Tensor  # (B, S) int64: argmax class, or the sampled one for a hypothesis

    @classmethod
    def concat(cls, outputs: list['BoxOutputs']) -> 'BoxOutputs':
        """Outputs stacked along the batch axis (e.g. the hypotheses of one window, to decode at once)."""
        return cls(**{f.name: torch.cat([getattr(o, f.name) for o in outputs]) for f in fields(cls)})

    def rows(self, index: slice) -> 'BoxOutputs':
        """The batch rows at `index` (e.g. one window's hypotheses out of a batch of windows)."""
        return BoxOutputs(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


class P2RNet(PoseEncoder, Voting, Proposals, InteractionEvidence, BoxDecoders):
    """The network. `forward` is for training and validation; inference uses encode + decode_*."""

    def __init__(self, config: P2RNetConfig) -> None:
        """Build every stage at the sizes of `config`."""
        super().__init__()
        if not isinstance(config, P2RNetConfig):
            raise ValueError(f'config must be a P2RNetConfig, got {type(config).__name__}')
        self.config = config
        # In this order, which is the order of the parameters' random initialisation.
        self.build_pose_encoder(config)
        self.build_voting(config)
        self.build_proposals(config)
        self.build_box_decoders(config)
        self.build_interaction_head(config)  # last: networks without it keep their initial draws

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

    def encode(self, joints: torch.Tensor, mask: torch.Tensor | None = None,
               resting: torch.Tensor | None = None) -> Encoding:
        """Run everything up to the mode scores, once per batch of windows.

        joints: (B, num_frames, 22, 3) canonical SMPL-22 in REP 103 metres, the floor at z = 0
        and the window near the origin; missing joints already filled (e.g. with the parent's
        position) and marked False in mask (B, num_frames, 22), whose features are then zeroed.
        resting: (B, num_frames) bool, the frames whose body rests on something long enough
        (preprocess.resting_model_frames, judged on the source frames), kept as Encoding.resting
        for decoding's seat evidence (None: the model frames' posture alone, however brief).
        """
        self._check_input(joints, mask)
        joints = joints.to(self.adjacency.dtype)
        root = joints[:, :, ROOT]
        features = self.frame_features(joints, mask)
        seeds, vote_xyz, vote_features = self.cast_votes(root, features)
        picks, groups, centres, proposal = self.propose(vote_xyz, vote_features, features)
        objectness_logits, class_logits = self.objectness_and_class(proposal)
        interaction_logits = self.frame_interaction(features)
        feet = joints[:, :, FOOT_JOINTS]
        if mask is not None:  # a foot filled in at its knee stood nowhere
            feet = feet.masked_fill(~mask[:, :, FOOT_JOINTS, None], float('nan'))
        return Encoding(
            root=root, feet=feet, seed_index=seeds,
            resting=resting_frames(joints, mask) if resting is None else resting,
            seed_skeleton=gather(joints, seeds),
            vote_xyz=vote_xyz, proposal_index=picks, proposal_xyz=centres,
            center_scores=self.center.mode_scores(proposal),
            size_scores=self.size.mode_scores(proposal),
            heading_scores=self.heading.mode_scores(proposal),
            objectness_logits=objectness_logits, class_logits=class_logits,
            interaction_logits=interaction_logits,
            evidence_logits=self.proposal_evidence(interaction_logits, seeds, groups))

    def _boxes(self, enc: Encoding, offset: torch.Tensor, log_size: torch.Tensor,
               heading: torch.Tensor, labels: torch.Tensor) -> BoxOutputs:
        return BoxOutputs(center=enc.proposal_xyz + offset, log_size=log_size, heading=heading,
                          objectness_logits=enc.objectness_logits,
                          class_logits=enc.class_logits, evidence_logits=enc.evidence_logits,
                          labels=labels)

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

    def decode_samples(self, enc: Encoding, n: int,
                       generator: torch.Generator | int | Sequence[torch.Generator | int],
                       proposals: torch.Tensor | None = None) -> list[BoxOutputs]:
        """Draw n layout hypotheses from one encoding: classes from the softmax, boxes from the
        gated mixtures (each the mean of num_draws draws).

        generator: a torch.Generator or an integer seed, or a sequence of B of them, one per batch
        row. All n are drawn at once from one block of uniform numbers, whose row i belongs to
        hypothesis i: the first k of n are the k a call with n = k returns. With one generator
        per row, row b's block is the one a batch of that window alone draws from its generator,
        so a batch of windows gets the hypotheses each window would get on its own.
        proposals: an optional (B, S) bool mask of the proposals whose boxes are wanted (those that
        can pass the objectness threshold); the others get NaN boxes. The uniform block is the
        same either way, so a wanted proposal's boxes do not depend on the mask.
        """
        require_count(n, 'n')
        scores = (enc.center_scores, enc.size_scores, enc.heading_scores)
        b, s, _ = enc.center_scores.shape
        if isinstance(generator, Sequence) and len(generator) != b:
            raise ValueError(f'generator: expected one per batch row ({b}), got {len(generator)}')
        generators = [_generator(g, enc.root.device)
                      for g in (generator if isinstance(generator, Sequence) else [generator])]
        if proposals is not None and (not isinstance(proposals, torch.Tensor)
                                      or proposals.dtype != torch.bool or proposals.shape != (b, s)):
            raise ValueError(f'proposals must be a bool tensor of shape ({b}, {s}), got '
                             f'{getattr(proposals, "dtype", type(proposals))} '
                             f'{tuple(getattr(proposals, "shape", ()))}')
        # One block of uniforms, hypothesis-major: hypothesis i reads row i whatever n is, so the
        # first k of n hypotheses are the k that n = k gives. Per proposal: the class, then the boxes.
        shape = (n, b // len(generators), s, 1 + self.box_uniforms)
        uniforms = torch.cat([torch.rand(shape, generator=g, device=enc.root.device,
                                         dtype=enc.center_scores.dtype) for g in generators], dim=1)
        with torch.no_grad():
            cumulative = enc.class_logits.softmax(-1).cumsum(-1)  # (B, S, C)
            labels = torch.searchsorted(cumulative.expand(n, -1, -1, -1).contiguous(),
                                        uniforms[..., :1].contiguous(), right=True)[..., 0]
            labels = labels.clamp(max=cumulative.shape[-1] - 1)  # a rounding shortfall of the last sum
            box_uniforms = uniforms[..., 1:]
            if proposals is not None:
                scores = tuple(pi[proposals] for pi in scores)
                box_uniforms = box_uniforms[:, proposals]
            center, size, heading = (self._wanted(values, proposals, b, s)
                                     for values in self.sampled_boxes(scores, box_uniforms))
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


def _generator(generator: torch.Generator | int, device: torch.device) -> torch.Generator:
    """A generator as given, or a fresh one on `device` seeded with an int."""
    if isinstance(generator, int) and not isinstance(generator, bool):
        return torch.Generator(device=device).manual_seed(generator)
    if not isinstance(generator, torch.Generator):
        raise ValueError(f'generator must be a torch.Generator or an int seed, got '
                         f'{type(generator).__name__}')
    return generator


def fold_batch_norms(model: P2RNet) -> P2RNet:
    """An inference copy of the network with every BatchNorm folded into the layer before it.

    In eval mode a BatchNorm is a fixed per-channel scale and shift, so a Linear followed by one
    is a Linear with scaled weights and a bias (GraphTemporalBlock.fold_batch_norms says how its
    own fold). The encoder then runs about 12 % faster on one core with outputs equal to about
    1e-5 (test_p2rnet). The copy is for inference only: its parameters are not a checkpoint of the
    original's layout.
    """
    folded = copy.deepcopy(model).eval()
    with torch.no_grad():
        for module in list(folded.modules()):
            for name, child in list(module.named_children()):
                if isinstance(child, nn.Sequential):
                    setattr(module, name, fold_sequential(child))
            if isinstance(module, GraphTemporalBlock):
                module.fold_batch_norms()
    return folded


def count_parameters(model: nn.Module) -> int:
    """Number of trainable scalars."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
