"""Training P2R-Net: `p2r train --data DIR --preset small --out runs/NAME`.

A plain loop in the nanoGPT spirit: examples are made on the fly from the dataset with fresh
augmentation each epoch (seeded by epoch and index, so a run is reproducible), Adam with step
decay, validation mAP after every epoch on the split's own validation part, and two checkpoints:
`best` (highest validation mAP@0.5) and `last` (with the optimiser state, for --resume).
Runs on CUDA when there is one, and on several GPUs under torchrun (DDP).
"""

import dataclasses
import json
import math
import os
import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import DataLoader, DistributedSampler
from tqdm import tqdm

from p2r_ros.core.classes import CLASSES
from p2r_ros.core.files import atomic_output, check_outputs, sha256_file
from p2r_ros.inference.checkpoint import (
    OPTIMIZER_PREFIX,
    checkpoint_paths,
    load_checkpoint,
    model_tensors,
    save_checkpoint,
)
from p2r_ros.model import (
    LOSS_TERMS,
    DecodeConfig,
    LossConfig,
    P2RNet,
    P2RNetConfig,
    TrainConfig,
    class_sizes,
    compute_loss,
    count_parameters,
    sizes_from_json,
    sizes_to_json,
)
from p2r_ros.model.loss import class_weights
from p2r_ros.training.augment import AugmentConfig, make_example
from p2r_ros.training.curves import plot_history
from p2r_ros.training.data import MANIFEST, Sample, open_dataset
from p2r_ros.training.evaluation import detect, evaluation_examples, ground_truth, score


class ExampleSet(torch.utils.data.Dataset):
    """Augmented training examples; set `epoch` before each epoch for fresh variations."""

    def __init__(self, samples: list[Sample], num_frames: int, augment: AugmentConfig,
                 seed: int) -> None:
        self.samples, self.num_frames, self.augment, self.seed = samples, num_frames, augment, seed
        self.epoch = 0

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int) -> dict[str, np.ndarray]:
        rng = np.random.default_rng([self.seed, self.epoch, index])
        return make_example(self.samples[index], self.num_frames, self.augment, rng)


def target_class_sizes(samples: list[Sample], templates: int) -> np.ndarray:
    """class_sizes of the samples' targets: what a run records in its checkpoints for decoding."""
    return class_sizes(np.concatenate([s.target_boxes for s in samples]),
                       np.concatenate([s.target_class_ids for s in samples]), templates)


def checkpoint_class_sizes(checkpoint: str | Path, templates: int) -> np.ndarray:
    """The class sizes another checkpoint records (its data.class_sizes), for a run that must
    decode with them: a short fine-tune on one narrow dataset would otherwise fit every box to
    that dataset's furniture alone.
    """
    _, meta = load_checkpoint(checkpoint)
    recorded = meta.get('data', {}).get('class_sizes') if isinstance(meta.get('data'), dict) else None
    if recorded is None:
        raise ValueError(f'--class-sizes-from {checkpoint} records no data.class_sizes')
    sizes = sizes_from_json(recorded)
    if sizes.shape[1] != templates:
        raise ValueError(f'--class-sizes-from {checkpoint} records {sizes.shape[1]} sizes per class; '
                         f'the preset decodes with {templates}')
    return sizes


def checkpoint_meta(preset: str, model_config: P2RNetConfig, train_config: TrainConfig,
                    loss_config: LossConfig, decode_config: DecodeConfig, split_level: str,
                    data_info: dict, extra: dict) -> dict:
    """The JSON half of a checkpoint (docs/ARCHITECTURE.md §4.5)."""
    return {'preset': preset, 'model': asdict(model_config), 'train': asdict(train_config),
            'loss': asdict(loss_config), 'decode': asdict(decode_config),
            'data': {'split': split_level, **data_info},
            **extra}


def split_samples(datasets: Sequence[Path], part: str, limit: int | None) -> tuple[list[Sample],
                                                                                   list[int]]:
    """The samples of one split part of every dataset, at most `limit` from each, and the count
    each dataset gave.
    """
    samples, counts = [], []
    for root in datasets:
        taken = list(open_dataset(root, part))[:limit]
        samples += taken
        counts.append(len(taken))
    return samples, counts


def _distributed() -> tuple[int, int, torch.device]:
    """(rank, world size, device); starts the process group under torchrun."""
    if 'WORLD_SIZE' in os.environ and int(os.environ['WORLD_SIZE']) > 1:
        backend = 'nccl' if torch.cuda.is_available() else 'gloo'
        dist.init_process_group(backend)
        rank, world = dist.get_rank(), dist.get_world_size()
        if torch.cuda.is_available():
            local = int(os.environ.get('LOCAL_RANK', 0))
            torch.cuda.set_device(local)
            return rank, world, torch.device('cuda', local)
        return rank, world, torch.device('cpu')
    return 0, 1, torch.device('cuda' if torch.cuda.is_available() else 'cpu')


def _optimizer_tensors(optimizer: torch.optim.Optimizer) -> tuple[dict[str, torch.Tensor], dict]:
    """Adam's state as flat tensors plus the JSON-able rest (safetensors holds tensors only)."""
    state = optimizer.state_dict()
    tensors, scalars = {}, {}
    for index, values in state['state'].items():
        for key, value in values.items():
            if torch.is_tensor(value) and value.ndim > 0:
                tensors[f'{OPTIMIZER_PREFIX}{index}.{key}'] = value
            else:
                scalars[f'{index}.{key}'] = float(value)
    return tensors, {'scalars': scalars, 'param_groups': state['param_groups']}


def _restore_optimizer(optimizer: torch.optim.Optimizer, tensors: dict[str, torch.Tensor],
                       saved: dict) -> None:
    state: dict[int, dict] = {}
    for name, value in tensors.items():
        if name.startswith(OPTIMIZER_PREFIX):
            index, key = name[len(OPTIMIZER_PREFIX):].split('.', 1)
            state.setdefault(int(index), {})[key] = value
    for name, value in saved['scalars'].items():
        index, key = name.split('.', 1)
        state.setdefault(int(index), {})[key] = torch.tensor(value)
    optimizer.load_state_dict({'state': state, 'param_groups': saved['param_groups']})


@dataclass(frozen=True)
class _RunSpec:
    """What a run trains and on what: fixed at its start, written into every checkpoint."""

    preset: str
    model: P2RNetConfig
    train: TrainConfig
    loss: LossConfig
    decode: DecodeConfig
    split_level: str
    data_info: dict

    def meta(self, extra: dict) -> dict:
        return checkpoint_meta(self.preset, self.model, self.train, self.loss, self.decode,
                               self.split_level, self.data_info, extra)


def train(data: str | Path | Sequence[str | Path], preset: str, out: str | Path,
          split_level: str = 's1', epochs: int | None = None, resume: bool = False, seed: int = 0,
          max_train: int | None = None, max_val: int | None = None, workers: int = 0,
          init: str | Path | None = None, lr: float | None = None,
          class_sizes_from: str | Path | None = None, progress: bool = True) -> dict:
    """Train a preset on a split level ('s1' or 's2') of one dataset or several; return the final
    history entry.

    Several datasets train as one: their training parts pooled, their validation parts too, each
    dataset's own split (a later generator version beside an earlier one keeps the earlier's
    behaviour in the model). max_train and max_val limit each dataset. lr replaces the preset's
    starting rate (the schedule's decays follow it), and is recorded as the run's train config
    in every checkpoint. class_sizes_from: a checkpoint whose class sizes the run validates with
    and records, in place of its own training targets'.
    """
    datasets = [Path(data)] if isinstance(data, str | Path) else [Path(d) for d in data]
    out = Path(out)
    if not datasets:
        raise ValueError('no dataset to train on')
    sources = [path for c in (init, class_sizes_from) if c is not None for path in checkpoint_paths(c)]
    check_outputs([*datasets, *sources],
                  {'--out': out}, directories=('--out',))
    hashes = [sha256_file(root / MANIFEST) if (root / MANIFEST).is_file() else str(root.resolve())
              for root in datasets]
    if len(set(hashes)) < len(hashes):
        raise ValueError('the same dataset is given twice: '
                         + ', '.join(str(d) for d, h in zip(datasets, hashes, strict=True)
                                     if hashes.count(h) > 1))
    if split_level not in ('s1', 's2'):
        raise ValueError(f'split must be s1 or s2, got {split_level!r}')
    train_config = TrainConfig.from_preset(preset)
    if lr is not None:
        train_config = dataclasses.replace(train_config, lr=lr)
    decode_config = DecodeConfig.from_preset(preset)
    epochs = epochs or train_config.epochs
    train_samples, train_counts = split_samples(datasets, f'{split_level}/train', max_train)
    val_samples, val_counts = split_samples(datasets, f'{split_level}/val', max_val)
    for root, trains, vals in zip(datasets, train_counts, val_counts, strict=True):
        if not trains or not vals:
            raise ValueError(f'{root}: split {split_level} needs training and validation sequences')
    if out.exists() and any(out.iterdir()) and not resume:
        raise ValueError(f'{out} is not empty; pass --resume to continue the run there')
    # What names the training data in every checkpoint, the manifest hashes read once, and the
    # typical sizes per class that decoding fits boxes to (decode_boxes): its targets', or those
    # of --class-sizes-from.
    sizes = (target_class_sizes(train_samples, decode_config.size_templates) if class_sizes_from is None
             else checkpoint_class_sizes(class_sizes_from, decode_config.size_templates))
    spec = _RunSpec(preset, P2RNetConfig.from_preset(preset), train_config, LossConfig.from_preset(preset),
                    decode_config, split_level,
                    {'datasets': [{'path': str(root), 'manifest_sha256': digest,
                                   'train_sequences': trains, 'val_sequences': vals}
                                  for root, digest, trains, vals in zip(datasets, hashes, train_counts,
                                                                        val_counts, strict=True)],
                     'train_sequences': len(train_samples), 'val_sequences': len(val_samples),
                     'init': None if init is None else str(init),
                     'class_sizes': sizes_to_json(sizes),
                     **({} if class_sizes_from is None else {'class_sizes_from': str(class_sizes_from)})})
    rank, world, device = _distributed()
    torch.manual_seed(seed + rank)
    out.mkdir(parents=True, exist_ok=True)

    model = P2RNet(spec.model).to(device)
    optimizer = torch.optim.AdamW(model.parameters(), lr=train_config.lr,
                                  weight_decay=train_config.weight_decay)
    history: list[dict] = []
    start_epoch, best_map = 0, -math.inf
    if resume:
        tensors, meta = load_checkpoint(out / 'last')
        model.load_state_dict(model_tensors(tensors))
        _restore_optimizer(optimizer, tensors, meta['optimizer'])
        start_epoch, best_map, history = meta['epoch'] + 1, meta['best_map'], meta['history']
    elif init is not None:
        _load_init(model, init, preset)
    scheduler = _scheduler(optimizer, train_config, epochs, start_epoch, resume)
    trained = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model

    targets = Counter(label for sample in train_samples for label in sample.target_labels)
    label_weights = class_weights([targets[name] for name in CLASSES], spec.loss.class_balance).to(device)
    examples = ExampleSet(train_samples, spec.model.num_frames, AugmentConfig(), seed)
    sampler = DistributedSampler(examples, world, rank, seed=seed) if world > 1 else None
    val_examples = validation_examples(val_samples, spec.model.num_frames)
    val_truth = ground_truth(val_examples)
    if rank == 0:
        print(f'P2R-Net {preset}: {count_parameters(model):,} parameters, {len(train_samples)} '
              f'training and {len(val_samples)} validation sequences, device {device}')
    for epoch in range(start_epoch, epochs):
        examples.epoch = epoch
        if sampler is not None:
            sampler.set_epoch(epoch)
        loader = DataLoader(examples, batch_size=train_config.batch_size, shuffle=sampler is None,
                            sampler=sampler, num_workers=workers, drop_last=True,
                            generator=torch.Generator().manual_seed(seed + epoch))
        began = time.perf_counter()
        batches = tqdm(loader, desc=f'epoch {epoch + 1}/{epochs}', disable=not progress or rank != 0)
        losses = _train_epoch(trained, batches, optimizer, spec.loss, label_weights, device)
        lr = optimizer.param_groups[0]['lr']  # the rate this epoch trained at
        scheduler.step()
        if rank != 0:
            continue
        ml, _, _ = detect(model, val_examples, decode_config, sizes, progress=progress)
        val = score(ml, val_truth)
        seconds = time.perf_counter() - began
        entry = {'epoch': epoch, 'lr': lr, 'seconds': seconds,
                 'train_sequences_per_s': len(loader) * train_config.batch_size * world / seconds,
                 'loss': losses, 'val_map@0.25': val['map@0.25'], 'val_map@0.5': val['map@0.5']}
        history.append(entry)
        print(f'epoch {epoch + 1}: loss {losses["total"]:.3f}, val mAP@0.25 '
              f'{val["map@0.25"]:.3f}, mAP@0.5 {val["map@0.5"]:.3f}')
        best_map = _save_epoch(out, spec, model, optimizer, epoch, history, val, best_map)
    if world > 1:
        dist.destroy_process_group()
    return history[-1] if history else {}


def validation_examples(samples: list[Sample], num_frames: int) -> list[dict[str, np.ndarray]]:
    """The validation view: each sequence cut to one window of the longest training length (the
    node's 120 s) as the node cuts it, so that the best epoch is the best on the windows users send.
    """
    return evaluation_examples(samples, num_frames,
                               AugmentConfig.node_window(AugmentConfig().window_s[1]))


def _load_init(model: P2RNet, init: str | Path, preset: str) -> None:
    """Continue from earlier weights with a fresh schedule. The sizes that shape no parameter
    (num_frames, num_seeds, num_draws, ...) may differ: a fine-tune to a new timeline.
    """
    tensors, _ = load_checkpoint(init)
    try:
        missing, unexpected = model.load_state_dict(model_tensors(tensors), strict=False)
    except RuntimeError as error:  # a tensor of another shape
        raise ValueError(f'--init {init} does not fit preset {preset!r}: '
                         f'{str(error).splitlines()[0]}') from None
    # Weights from before the scene context leave it at its zero start, and weights from before
    # the interaction head leave it at its random start.
    fresh = ('scene.', 'interaction.')
    misfits = sorted(unexpected) + [name for name in missing if not name.startswith(fresh)]
    if misfits:
        raise ValueError(f'--init {init} does not fit preset {preset!r}: it lacks or adds '
                         f'{", ".join(misfits[:4])}{" ..." if len(misfits) > 4 else ""}')


def _scheduler(optimizer: torch.optim.Optimizer, config: TrainConfig, epochs: int, start_epoch: int,
               resume: bool) -> torch.optim.lr_scheduler.MultiStepLR:
    """The preset's step decays, stretched to a shorter or longer run than the preset's."""
    scale = epochs / config.epochs
    milestones = sorted({round(m * scale) for m in config.milestones} - {0}) or [epochs]
    if resume:
        # The saved rate may already include the decay at start_epoch, which the scheduler's first
        # step applies again: start from the rate of the epoch before, in closed form.
        decays = sum(m <= start_epoch - 1 for m in milestones)
        for group in optimizer.param_groups:
            group['lr'] = group['initial_lr'] * config.gamma ** decays
    # A resumed optimiser carries its groups' initial_lr, which last_epoch > -1 needs.
    return torch.optim.lr_scheduler.MultiStepLR(optimizer, milestones, config.gamma,
                                                last_epoch=start_epoch - 1)


def _train_epoch(trained: torch.nn.Module, batches: tqdm, optimizer: torch.optim.Optimizer,
                 loss_config: LossConfig, label_weights: torch.Tensor,
                 device: torch.device) -> dict[str, float]:
    """One pass over the batches; the mean of each loss term."""
    trained.train()
    sums = {term: 0.0 for term in (*LOSS_TERMS, 'total')}
    for step, batch in enumerate(batches, 1):
        batch = {k: v.to(device) for k, v in batch.items()}
        enc, outputs = trained(batch['joints'], batch['mask'])
        losses = compute_loss(enc, outputs, batch['boxes'], batch['labels'], batch['box_mask'],
                              loss_config, batch['interaction'] if loss_config.interaction_votes
                              else None, label_weights)
        optimizer.zero_grad(set_to_none=True)
        losses['total'].backward()
        optimizer.step()
        for term in sums:
            sums[term] += float(losses[term].detach())
        batches.set_postfix(loss=f'{sums["total"] / step:.3f}')
    return {k: v / max(len(batches), 1) for k, v in sums.items()}


def _save_epoch(out: Path, spec: _RunSpec, model: P2RNet, optimizer: torch.optim.Optimizer,
                epoch: int, history: list[dict], val: dict, best_map: float) -> float:
    """`best` when validation mAP@0.5 improved, `last` with the optimiser, the history and its
    curves; returns the best mAP@0.5 so far.
    """
    base = {'epoch': epoch, 'history': history, 'metrics': {
        'val_map@0.25': val['map@0.25'], 'val_map@0.5': val['map@0.5'], 'val_ap@0.5': val['ap@0.5']}}
    if val['map@0.5'] > best_map:
        best_map = val['map@0.5']
        save_checkpoint(out / 'best', model.state_dict(), spec.meta({**base, 'best_map': best_map}))
    opt_tensors, opt_meta = _optimizer_tensors(optimizer)
    save_checkpoint(out / 'last', {**model.state_dict(), **opt_tensors},
                    spec.meta({**base, 'best_map': best_map, 'optimizer': opt_meta}))
    with atomic_output(out / 'history.json') as tmp:
        tmp.write_text(json.dumps(history, indent=1) + '\n')
    plot_history(history, out / 'curves.png')
    return best_map
