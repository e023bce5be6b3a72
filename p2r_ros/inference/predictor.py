"""The Predictor: trained weights in, Layouts out, for any Trajectory (docs/ARCHITECTURE.md §4.1).

Inputs need not be room-centred or have the floor at z = 0: the window's horizontal offset and the
floor height (from the feet unless the caller gives it) are taken out before the model and put back
on the boxes after. The maximum-likelihood layout and any number of sampled layouts share one
encoder pass; only the mixture decoders run per hypothesis.
"""

from collections.abc import Sequence
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np
import torch

from p2r_ros.core.checks import require_count
from p2r_ros.core.layout import Layout, Prediction
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.checkpoint import load_checkpoint, model_tensors
from p2r_ros.inference.errors import CheckpointError
from p2r_ros.inference.preprocess import model_input, resting_model_frames
from p2r_ros.model import (
    BoxOutputs,
    DecodeConfig,
    Encoding,
    P2RNet,
    P2RNetConfig,
    decode_boxes,
    fold_batch_norms,
    passing_objectness,
    sizes_from_json,
)
from p2r_ros.model.decode import objectness_threshold, set_on_floor, with_class_sizes
from p2r_ros.model.seats import KIND_SHARE, RestSeats, rest_seats

WEIGHTS_DIR = Path(__file__).resolve().parents[1] / 'weights'
DEFAULT_WEIGHTS = WEIGHTS_DIR / 'p2r_small'


def torch_device(name: str) -> torch.device:
    """The torch device a `device` setting names; a ValueError says why it cannot be used here
    (a misspelt name, CUDA asked for on a machine without it) before any weights are read.
    """
    try:
        device = torch.device(name)
    except (RuntimeError, TypeError):
        raise ValueError(f'device {name!r} is not a torch device: use cpu, cuda or cuda:N') from None
    if device.type == 'cuda':
        if not torch.cuda.is_available():
            raise ValueError(f'device {name!r}: CUDA is not available on this machine; use cpu')
        if (device.index or 0) >= torch.cuda.device_count():
            raise ValueError(f'device {name!r}: this machine has {torch.cuda.device_count()} CUDA '
                             f'devices')
    elif device.type != 'cpu':
        raise ValueError(f'device {name!r}: only cpu and cuda devices are supported')
    return device


class Predictor:
    """A P2R-Net with its decoding settings, ready for inference on one device."""

    def __init__(self, model: P2RNet, decode_config: DecodeConfig, meta: dict | None = None) -> None:
        """meta: the checkpoint's JSON; its data's class_sizes, if any, are what boxes are fitted to."""
        self.model = model.eval()  # as trained: what checkpoints hold
        self.network = fold_batch_norms(self.model)  # the same function, faster: what inference runs
        self.decode_config = decode_config
        self.meta = meta or {}
        self.device = next(model.parameters()).device
        data = self.meta.get('data', {})
        if not isinstance(data, dict):
            raise CheckpointError(f'{self.meta.get("checkpoint", "checkpoint")}: checkpoint data must '
                                  f'be a mapping, got {type(data).__name__}')
        sizes = data.get('class_sizes')
        try:
            self.class_sizes = None if sizes is None else sizes_from_json(sizes)
        except (ValueError, TypeError, AttributeError) as error:
            raise CheckpointError(f'{self.meta.get("checkpoint", "checkpoint")}: data.class_sizes is '
                                  f'not a table of sizes per class ({error})') from None

    @classmethod
    def load(cls, path: str | Path | None = None, device: str = 'cpu') -> 'Predictor':
        """The shipped default weights, or a checkpoint NAME(.json|.safetensors)."""
        path = DEFAULT_WEIGHTS if path is None else Path(path)
        tensors, meta = load_checkpoint(path)
        return cls.from_tensors(tensors, {**meta, 'checkpoint': str(path)}, device)

    @classmethod
    def from_tensors(cls, tensors: dict[str, torch.Tensor], meta: dict,
                     device: str = 'cpu') -> 'Predictor':
        """The network of a checkpoint's JSON (`meta`, as load_checkpoint returns it) with these
        weights: a checkpoint not yet written, such as the mean of others (p2r_ros.training.average).
        """
        where = meta.get('checkpoint', 'checkpoint')
        try:
            config = P2RNetConfig.from_mapping(meta.get('model'), 'checkpoint model')
            decode = DecodeConfig.from_mapping(meta.get('decode'), 'checkpoint decode')
        except ValueError as error:
            raise CheckpointError(f'{where}: {error}') from None
        model = P2RNet(config)
        try:
            model.load_state_dict(model_tensors(tensors))
        except RuntimeError as error:
            raise CheckpointError(f'checkpoint {where} does not fit its own config: '
                                  f'{str(error).splitlines()[0]}') from None
        return cls(model.to(torch_device(device)), decode, meta)

    @classmethod
    def untrained(cls, preset: str = 'small', seed: int = 0) -> 'Predictor':
        """A model with random weights of a preset: the real code path, for tests and benches."""
        torch.manual_seed(seed)
        config = P2RNetConfig.from_preset(preset)
        return cls(P2RNet(config), DecodeConfig.from_preset(preset),
                   {'preset': preset, 'model': asdict(config), 'untrained': True})

    def warm_up(self, samples: int = 2) -> None:
        """Run the model twice on a made-up window, so that the first real window does not pay
        for the allocator's and the kernels' first-call set-up (3-7x a warm call on a CPU).
        """
        joints = np.random.default_rng(0).normal(0.0, 0.3, (64, 22, 3))
        joints[..., 2] += 1.0
        window = Trajectory.from_array(joints, fps=5.0)
        for _ in range(2):
            self.predict_with_samples(window, samples)

    @property
    def num_frames(self) -> int:
        """Frames the model resamples every window to."""
        return self.model.config.num_frames

    def _encode(self, trajs: Sequence[Trajectory], floors: Sequence[float | None],
                ) -> tuple[Encoding, list[np.ndarray], list[np.ndarray]]:
        """One encoder pass over the windows stacked as a batch, each window's offset and its
        joints as the network saw them (model frame).
        """
        inputs = []
        for traj, floor in zip(trajs, floors, strict=True):
            if not isinstance(traj, Trajectory):
                raise ValueError(f'expected a Trajectory, got {type(traj).__name__}')
            joints, mask, offset = model_input(traj.joints, traj.mask, traj.times_s, self.num_frames,
                                               floor=floor)
            # Timed on the source's frames, for the seat evidence only (the posture of every
            # stored pose: 2.4 ms for a 2-minute window at 30 Hz, docs/BENCHMARKS.md).
            resting = (resting_model_frames(traj.joints, traj.mask, traj.times_s, self.num_frames,
                                            offset[2]) if self._uses_posture else None)
            inputs.append((joints, mask, resting, offset))
        joints, masks, resting, offsets = zip(*inputs, strict=True)
        with torch.no_grad():
            enc = self.network.encode(
                torch.from_numpy(np.stack(joints)).to(self.device),
                torch.from_numpy(np.stack(masks)).to(self.device),
                None if resting[0] is None else torch.from_numpy(np.stack(resting)).to(self.device))
        return enc, list(offsets), list(joints)

    @property
    def _uses_posture(self) -> bool:
        return self.decode_config.seat_evidence or self.decode_config.seat_completion

    def _rest_seats(self, enc: Encoding, joints: Sequence[np.ndarray], trajs: Sequence[Trajectory],
                    threshold: float | None) -> list[RestSeats] | None:
        """Each window's seats under its rests (p2r_ros.model.seats), fitted to the class sizes and
        set on the floor as the network's boxes are; None with decode.seat_completion off.
        """
        config = self.decode_config
        if not config.seat_completion:
            return None
        limit = objectness_threshold(config, 'publish', threshold)
        interaction = torch.sigmoid(enc.interaction_logits).cpu().numpy()
        resting = enc.resting.cpu().numpy().astype(bool)
        feet = enc.feet.cpu().numpy()
        found = []
        for w, traj in enumerate(trajs):
            seats = rest_seats(joints[w], resting[w], interaction[w],
                               traj.duration_s / (len(joints[w]) - 1), limit, feet[w])
            if len(seats):
                fitted = with_class_sizes(seats.boxes, seats.labels, self.class_sizes, config.size_prior)
                seats = replace(seats, boxes=set_on_floor(fitted, seats.labels, config.floor_gap))
            found.append(seats)
        return found

    def _layouts(self, out: BoxOutputs, enc: Encoding, rows: Sequence[int],
                 offsets: Sequence[np.ndarray], seats: Sequence[RestSeats] | None,
                 trajs: Sequence[Trajectory], threshold: float | None) -> list[Layout]:
        """The layout of each batch row of `out`, row i decoded against window rows[i] of `enc`,
        in the model frame of offsets[i], given the seats[i] it lacks (None: none), and stamped
        by trajs[i].
        """
        index = torch.as_tensor(list(rows), dtype=torch.long, device=enc.root.device)

        def per_row(t: torch.Tensor) -> torch.Tensor:
            # A window's hypotheses share its tensors (stride 0): one far-box and path test for all.
            if len(set(rows)) == 1:
                return t[index[:1]].expand(len(rows), *t.shape[1:])
            return t[index]

        found = decode_boxes(out, per_row(enc.root), self.decode_config, 'publish', threshold,
                             self.class_sizes, per_row(enc.resting), per_row(enc.feet))
        layouts = []
        for i, detections in enumerate(found):
            boxes, labels, scores = detections.boxes, detections.labels, detections.scores
            if seats is not None and len(seats[i]):
                add = seats[i].missing_from(boxes, labels, self.decode_config.nms_iou)
                boxes = np.vstack([boxes, seats[i].boxes[add]])
                labels = np.r_[labels, seats[i].labels[add]]
                scores = np.r_[scores, seats[i].objectness[add] * KIND_SHARE]
            boxes = boxes.copy()
            boxes[:, :3] += offsets[i]
            layouts.append(Layout.from_arrays(boxes, labels, scores, trajs[i].frame_id,
                                              int(trajs[i].timestamps_ns[-1])))
        return layouts

    def predict(self, traj: Trajectory, floor: float | None = None,
                threshold: float | None = None) -> Layout:
        """The maximum-likelihood layout of a trajectory window."""
        return self.predict_many([traj], [floor], threshold=threshold)[0].ml

    def sample(self, traj: Trajectory, n: int = 10, seed: int = 0, floor: float | None = None,
               threshold: float | None = None) -> list[Layout]:
        """Sampled layouts (n of them), reproducible for a seed."""
        return list(self.predict_with_samples(traj, n, seed, floor, threshold).samples)

    def predict_with_samples(self, traj: Trajectory, n: int = 10, seed: int = 0,
                             floor: float | None = None,
                             threshold: float | None = None) -> Prediction:
        """The ML layout and n sampled layouts from one encoder pass."""
        return self.predict_many([traj], [floor], n, seed, threshold)[0]

    def predict_many(self, trajs: Sequence[Trajectory], floors: Sequence[float | None] | None = None,
                     samples: int = 0, seed: int = 0,
                     threshold: float | None = None) -> list[Prediction]:
        """One Prediction per window (ML layout and `samples` sampled layouts), all the windows
        through the encoder as one batch: a small model's per-operation overhead is then paid
        once per batch, not once per window (docs/BENCHMARKS.md). Window i's prediction is the one
        predict_with_samples(trajs[i], samples, seed, floors[i], threshold) gives, up to float
        rounding: each window draws its samples from its own generator seeded with `seed`.
        """
        require_count(samples, 'samples', minimum=0)
        floors = [None] * len(trajs) if floors is None else list(floors)
        if len(floors) != len(trajs):
            raise ValueError(f'floors: expected one per window ({len(trajs)}), got {len(floors)}')
        if not trajs:
            return []
        enc, offsets, joints = self._encode(trajs, floors)
        seats = self._rest_seats(enc, joints, trajs, threshold)
        with torch.no_grad():
            ml = self._layouts(self.network.decode_ml(enc), enc, range(len(trajs)), offsets, seats,
                               trajs, threshold)
            if samples == 0:
                return [Prediction(ml=layout, samples=()) for layout in ml]
            # Only proposals that can pass the threshold are drawn (the draws are a fifth of a
            # window's time); the others could never become boxes.
            wanted = passing_objectness(enc.objectness_logits, enc.evidence_logits,
                                        self.decode_config, threshold=threshold)
            # Hypothesis-major rows: row h * B + w is hypothesis h of window w.
            hypotheses = BoxOutputs.concat(self.network.decode_samples(enc, samples, [seed] * len(trajs),
                                                                       wanted))
            predictions = []
            for w, (layout, offset, traj) in enumerate(zip(ml, offsets, trajs, strict=True)):
                drawn = self._layouts(hypotheses.rows(slice(w, None, len(trajs))), enc, [w] * samples,
                                      [offset] * samples, None if seats is None else [seats[w]] * samples,
                                      [traj] * samples, threshold)
                predictions.append(Prediction(ml=layout, samples=tuple(drawn)))
        return predictions
