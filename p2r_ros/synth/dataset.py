"""Generating a whole dataset directory: sharded in parallel, deterministic per seed, atomic.

Sequence i lives in room i * rooms // sequences and draws everything from a generator seeded by
(seed, i), so a dataset's bytes depend on the seed and the counts only, not on the worker count.
Shards are written by the workers into a hidden sibling directory that replaces the output only
once everything succeeded: an interrupted or failed run never leaves a dataset that looks complete.
"""

import json
import math
import multiprocessing
import os
import shutil
from collections import Counter
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from tqdm import tqdm

from p2r_ros.core.actions import ACTION_INDEX
from p2r_ros.core.resources import load_config
from p2r_ros.synth import GENERATOR_VERSION
from p2r_ros.synth.behaviour import LATEST, Behaviour, behaviour
from p2r_ros.synth.house import join_rooms
from p2r_ros.synth.navigation import Navigator
from p2r_ros.synth.rooms import generate_room
from p2r_ros.synth.scene import ROOM_KINDS, Room
from p2r_ros.synth.sequence import GenerationError, generate_sequence
from p2r_ros.synth.walk import generate_walk
from p2r_ros.training.data import FORMAT, FORMAT_VERSION, MANIFEST, SHARD_DIR, Sample, write_shard

MAX_ROOMS_PER_HOUSE = 3  # each join uses up a door of the house; rooms have one or two
_HOUSE_TRIES = 20


@dataclass(frozen=True)
class GenerateOptions:
    """What `p2r generate` was asked for; together with the config it fixes the output bytes."""

    sequences: int
    rooms: int
    seed: int
    fps: float
    internal_fps: float
    sequences_per_shard: int
    max_targets: int
    max_attempts: int
    rooms_per_house: int = 1  # > 1: each "room" is that many rooms joined door to door
    behaviour: int = LATEST  # p2r_ros.synth.behaviour profile: 1 rebuilds the first datasets
    minutes: float = 0.0  # > 0: each sequence is a walk of that many minutes (synth/walk.py)

    def room_of(self, sequence_id: int) -> int:
        """Index of the room a sequence is recorded in."""
        return sequence_id * self.rooms // self.sequences


def default_options(sequences: int, rooms: int | None = None, seed: int = 0,
                    fps: float | None = None, rooms_per_house: int = 1,
                    behaviour_version: int = LATEST, minutes: float = 0.0) -> GenerateOptions:
    """Options from config/generator.yaml, overridden by the arguments given. In a house of
    several rooms, a sequence (or each script of a walk) has up to max_targets interactions per room.
    """
    config = load_config('generator.yaml')
    if sequences < 1:
        raise ValueError(f'--sequences must be at least 1, got {sequences}')
    if not 1 <= rooms_per_house <= MAX_ROOMS_PER_HOUSE:
        raise ValueError(f'--rooms-per-house must be between 1 and {MAX_ROOMS_PER_HOUSE}, '
                         f'got {rooms_per_house}')
    behaviour(behaviour_version)  # a ValueError names the known versions
    if not minutes >= 0:
        raise ValueError(f'--minutes must be positive (or 0: no walks), got {minutes}')
    rooms = rooms if rooms is not None else math.ceil(sequences / config['sequences_per_room'])
    if not 1 <= rooms <= sequences:
        raise ValueError(f'--rooms must be between 1 and the sequence count {sequences}, got {rooms}')
    return GenerateOptions(
        sequences=sequences, rooms=rooms, seed=seed,
        fps=float(fps if fps is not None else config['store_fps']),
        internal_fps=float(config['internal_fps']),
        sequences_per_shard=int(config['sequences_per_shard']),
        max_targets=int(config['max_targets']) * rooms_per_house,
        max_attempts=int(config['max_attempts']),
        rooms_per_house=rooms_per_house,
        behaviour=behaviour_version,
        minutes=float(minutes),
    )


def room_id(index: int) -> str:
    """Stable name of the index-th room of a dataset."""
    return f'room_{index:05d}'


def room_kind(index: int, rooms_per_house: int = 1) -> str:
    """Kind of the index-th room: the kinds take turns, so every dataset has all of them; a
    house's rooms are of different kinds ('bedroom+living_room').
    """
    return '+'.join(ROOM_KINDS[(index * rooms_per_house + k) % len(ROOM_KINDS)]
                    for k in range(rooms_per_house))


class _HousePlanError(Exception):
    """A house plan that cannot be finished: some room fits at none of the doors before it."""


@lru_cache(maxsize=2)
def _room_and_navigator(seed: int, index: int, rooms_per_house: int, version: int) -> tuple:
    rng = np.random.default_rng([seed, 1, index])
    kinds = room_kind(index, rooms_per_house).split('+')
    style = behaviour(version)
    for _ in range(_HOUSE_TRIES):  # a whole new plan when a room fits at none of the doors
        try:
            room = _house(index, kinds, rng, style)
            return room, Navigator(room)
        except _HousePlanError as error:
            why = error
    raise RuntimeError(f'{room_id(index)}: no house of {"+".join(kinds)} in {_HOUSE_TRIES} plans ({why})')


def _house(index: int, kinds: list[str], rng: np.random.Generator, style: Behaviour) -> Room:
    """The rooms of `kinds` joined door to door; _HousePlanError when a kind fits at no door of the rooms
    before it in _HOUSE_TRIES draws (their free doors can all open where it has no room).
    """
    room = generate_room(room_id(index), rng, kind=kinds[0], style=style)
    for k, kind in enumerate(kinds[1:], 1):
        for _ in range(_HOUSE_TRIES):  # another room of the kind when this one fits at no door
            try:
                room = join_rooms(room, generate_room(f'{room_id(index)}.{k}', rng, kind=kind,
                                                      style=style), rng, room_id(index))
                break
            except ValueError:
                continue
        else:
            raise _HousePlanError(f'no {kind} fits at a door of {room.kind}')
    return room


def _generate_shard(task: tuple[GenerateOptions, int, Path]) -> dict:
    """Worker: generate and write one shard; return its statistics, never its data."""
    options, shard_index, shard_dir = task
    first = shard_index * options.sequences_per_shard
    last = min(first + options.sequences_per_shard, options.sequences)
    samples, failures = [], []
    for sequence_id in range(first, last):
        room, nav = _room_and_navigator(options.seed, options.room_of(sequence_id),
                                        options.rooms_per_house, options.behaviour)
        rng = np.random.default_rng([options.seed, 2, sequence_id])
        common = (sequence_id, room, nav, rng, options.internal_fps, options.fps,
                  options.max_targets, options.max_attempts)
        try:
            samples.append(generate_walk(*common, options.minutes, behaviour(options.behaviour))
                           if options.minutes else
                           generate_sequence(*common, behaviour(options.behaviour)))
        except GenerationError as error:
            failures.append(str(error))
    name = f'shard_{shard_index:05d}.npz'
    write_shard(shard_dir / name, samples)
    return {
        'file': name,
        'sequence_ids': [s.sequence_id for s in samples],
        'frames': [len(s.joints) for s in samples],
        'targets': [len(s.target_items) for s in samples],
        'classes': Counter(label for s in samples for label in s.target_labels),
        'interactions': Counter(kind for s in samples for kind in s.target_interactions),
        'stops': sum((stop_counts(s) for s in samples), Counter()),
        'failures': failures,
    }


STOP_KINDS: tuple[str, ...] = ('interaction', 'object', 'pause')


def stop_counts(sample: Sample) -> Counter:
    """How many times the person stops walking, by STOP_KINDS: to use a target ('interaction'),
    to grab something that is not one ('object': a detour grab), or with nothing ('pause').

    A stop is a run of frames between two walks; the idle start and end of a sequence are not.
    """
    walking = np.r_[True, sample.action == ACTION_INDEX['walk'], True]
    edges = np.flatnonzero(np.diff(walking.astype(np.int8)))
    counts = Counter(dict.fromkeys(STOP_KINDS, 0))
    for first, end in zip(edges[::2], edges[1::2], strict=True):
        if first == 0 or end == len(sample.action):
            continue
        used = sample.active_item[first:end]
        kind = 'interaction' if np.isin(used, sample.target_items).any() else \
            'object' if (used >= 0).any() else 'pause'
        counts[kind] += 1
    return counts


def make_splits(options: GenerateOptions, sequence_ids: list[int]) -> dict:
    """S1 (sequence level) and S2 (room level) splits, each with its own validation part."""
    fractions = load_config('generator.yaml')['splits']
    rng = np.random.default_rng([options.seed, 3])
    order = [sequence_ids[i] for i in rng.permutation(len(sequence_ids))]
    n_test = round(len(order) * fractions['s1_test_fraction'])
    n_val = round((len(order) - n_test) * fractions['s1_val_fraction'])
    s1 = {'test': sorted(order[:n_test]), 'val': sorted(order[n_test:n_test + n_val]),
          'train': sorted(order[n_test + n_val:])}
    by_room: dict[int, list[int]] = {}
    for sequence_id in sequence_ids:
        by_room.setdefault(options.room_of(sequence_id), []).append(sequence_id)
    rooms = [list(by_room)[i] for i in rng.permutation(len(by_room))]
    s2 = {'test': [], 'val': [], 'train': []}
    quota = {'test': fractions['s2_test_fraction'] * len(sequence_ids),
             'val': fractions['s2_val_fraction'] * len(sequence_ids)}
    for room in rooms:  # the first rooms fill test, then val; at least one training room stays
        part = next((p for p in ('test', 'val') if len(s2[p]) < quota[p]), 'train')
        if part != 'train' and room == rooms[-1] and not s2['train']:
            part = 'train'
        s2[part].extend(by_room[room])
    return {'s1': s1, 's2': {k: sorted(v) for k, v in s2.items()}}


def _check_output(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise ValueError(f'{out} exists and is not a directory')
    if out.is_dir() and any(out.iterdir()) and not force:
        raise ValueError(f'{out} is not empty; pass --force to replace it')


def generate_dataset(out: str | Path, options: GenerateOptions, workers: int = 1,
                     force: bool = False, progress: bool = True) -> dict:
    """Generate a dataset directory and return its manifest."""
    out = Path(out)
    _check_output(out, force)
    if workers < 1:
        raise ValueError(f'--workers must be at least 1, got {workers}')
    out.parent.mkdir(parents=True, exist_ok=True)
    partial = out.parent / f'.{out.name}.partial-{os.getpid()}'
    shutil.rmtree(partial, ignore_errors=True)
    (partial / SHARD_DIR).mkdir(parents=True)
    try:
        shard_count = math.ceil(options.sequences / options.sequences_per_shard)
        tasks = [(options, k, partial / SHARD_DIR) for k in range(shard_count)]
        shards = []
        with tqdm(total=options.sequences, unit='seq', disable=not progress,
                  desc='generate') as bar:
            for stats in _run(tasks, workers):
                shards.append(stats)
                bar.update(len(stats['sequence_ids']) + len(stats['failures']))
        manifest = _manifest(options, shards)
        (partial / MANIFEST).write_text(json.dumps(manifest, indent=1, sort_keys=True) + '\n')
        if out.exists():
            shutil.rmtree(out)
        partial.rename(out)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return manifest


def _run(tasks: list, workers: int):
    if workers == 1:
        yield from map(_generate_shard, tasks)
        return
    context = multiprocessing.get_context('spawn')
    with context.Pool(workers, maxtasksperchild=20) as pool:
        yield from pool.imap(_generate_shard, tasks)


def _manifest(options: GenerateOptions, shards: list[dict]) -> dict:
    ids = [i for shard in shards for i in shard['sequence_ids']]
    frames = [f for shard in shards for f in shard['frames']]
    targets = [t for shard in shards for t in shard['targets']]
    classes = sum((shard['classes'] for shard in shards), Counter())
    interactions = sum((shard['interactions'] for shard in shards), Counter())
    stops = sum((shard['stops'] for shard in shards), Counter())
    failures = [f for shard in shards for f in shard['failures']]
    rooms = sorted({options.room_of(i) for i in ids})
    return {
        'format': FORMAT,
        'format_version': FORMAT_VERSION,
        'generator_version': GENERATOR_VERSION,
        'behaviour': options.behaviour,
        **({'walk_minutes': options.minutes} if options.minutes else {}),
        'seed': options.seed,
        'fps': options.fps,
        'internal_fps': options.internal_fps,
        'counts': {
            'sequences': len(ids), 'requested_sequences': options.sequences,
            'failed_sequences': len(failures), 'rooms': len(rooms), 'frames': int(sum(frames)),
            'targets': int(sum(targets)), 'shards': len(shards),
        },
        'means': {
            'frames_per_sequence': float(np.mean(frames)) if frames else 0.0,
            'targets_per_sequence': float(np.mean(targets)) if targets else 0.0,
        },
        'class_histogram': dict(sorted(classes.items())),
        'interaction_histogram': dict(sorted(interactions.items())),
        'stop_histogram': {kind: stops[kind] for kind in STOP_KINDS},
        'targets_histogram': {str(k): v for k, v in sorted(Counter(targets).items())},
        'rooms': {room_id(r): room_kind(r, options.rooms_per_house) for r in rooms},
        'sequence_rooms': [room_id(options.room_of(i)) for i in ids],
        'failures': failures[:20],
        'splits': make_splits(options, ids),
        'shards': [{'file': s['file'], 'sequence_ids': s['sequence_ids'], 'frames': s['frames'],
                    'targets': s['targets']} for s in shards],
    }
