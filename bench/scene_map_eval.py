"""The scene map over long walks through a house, furniture-free real motion and the paper's demo.

Walks (`p2r generate --minutes 20 --rooms-per-house 3 --fps 30`, docs/SCENE_MAP.md): each runs
once through offline processing with the node's defaults and the shipped model (the windows and
their predictions are cached in --cache, under a key of the weights, their decoding and the node's
values, so map settings can be tried again without inference),
then the map is rebuilt from those windows with the MapSettings defaults and `--set NAME=VALUE`
overrides. Per walk: the final map (its shown objects, and every object, by --rank) against
every object used (mAP@0.25, mAP@0.5, recall@0.25), the per-window ML layouts on average against
the objects used within each window (as the model gave them, and as published: their confirmed
boxes) and against all, the best window's recall, duplicates,
and per true object the id and belief the map held after each visit (id switches on revisits).
Real clips (no furniture): the objects the map shows at the end, per clip and per minute. The
demo trajectory: what the map shows at the end.

    OMP_NUM_THREADS=1 .venv/bin/python bench/scene_map_eval.py data/generated/houses_2026 \
        data/generated/houses_2027 [--real ../shared/data/real_motion] [--demo] [--set miss=0.3]
"""

import argparse
import dataclasses
import hashlib
import json
from pathlib import Path

import numpy as np

from p2r_ros.bags.map_replay import RecordedWindow, object_arrays, record_windows, replay, snapshot, window_of
from p2r_ros.bags.offline import process_trajectory
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.files import atomic_output
from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.resources import share_path
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.inputs import load_trajectory
from p2r_ros.inference.predictor import Predictor
from p2r_ros.streaming.confirm import Confirmation, ConfirmSettings
from p2r_ros.streaming.params import (
    CONFIRM_PARAMS,
    MAP_PARAMS,
    defaults,
    make_confirm_settings,
    make_map_settings,
)
from p2r_ros.streaming.scene_map import MapSettings, SceneMap
from p2r_ros.training.data import Sample, open_dataset
from p2r_ros.training.scene_eval import Truth, duplicates, mean_score, score, visit_tracks
from p2r_ros.viz import render_map

DEMO = 'pose2room_demo_input_joints.npy'


def recorded(name: str, traj: Trajectory, predictor: Predictor, values: dict,
             cache: Path) -> list[RecordedWindow]:
    """The walk's windows and predictions, from the cache or predicted now (and cached).

    The cache file is named by a hash of the weights, their decoding and the node's values but its
    map_* and confirm_* ones (the replay's: windows are recorded as the model gave them), so a new
    model or window setting never reads another's windows.
    """
    window_values = {k: v for k, v in values.items() if k not in MAP_PARAMS and k not in CONFIRM_PARAMS}
    key = json.dumps([predictor.meta.get('tensors_sha256'), dataclasses.asdict(predictor.decode_config),
                      window_values], sort_keys=True, default=str)
    path = cache / f'{name}_{hashlib.sha256(key.encode()).hexdigest()[:16]}.npz'
    if path.exists():
        with np.load(path, allow_pickle=False) as archive:
            return _unpack(dict(archive), traj.frame_id)
    windows, _ = record_windows(traj, predictor, values)
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp, tmp.open('wb') as out:
        np.savez(out, **_pack(windows))
    return windows


def _pack(windows: list[RecordedWindow]) -> dict[str, np.ndarray]:
    """Arrays holding every window's frames and layouts exactly: layout k of window w is row
    w * per_window + k (the ML layout first), its boxes the rows [starts[i], starts[i + 1]).
    """
    layouts = [layout for w in windows for layout in (w.prediction.ml, *w.prediction.samples)]
    arrays = [layout.arrays() for layout in layouts]
    return {'spans': np.array([(w.first, w.end) for w in windows], dtype=np.int64).reshape(-1, 2),
            'per_window': np.array(1 + len(windows[0].prediction.samples) if windows else 1),
            'stamps': np.array([layout.stamp_ns for layout in layouts], dtype=np.int64),
            'starts': np.cumsum([0] + [len(a[0]) for a in arrays]),
            'boxes': np.concatenate([a[0] for a in arrays]) if arrays else np.zeros((0, 7)),
            'labels': (np.concatenate([a[1] for a in arrays]) if arrays else np.zeros(0)).astype(np.int64),
            'scores': np.concatenate([a[2] for a in arrays]) if arrays else np.zeros(0)}


def _unpack(data: dict[str, np.ndarray], frame_id: str) -> list[RecordedWindow]:
    """The windows _pack stored."""
    per, starts = int(data['per_window']), data['starts']
    boxes, labels, scores = data['boxes'], data['labels'].tolist(), data['scores'].tolist()
    layouts = [Layout(tuple(Box.from_row(CLASSES[labels[i]], scores[i], boxes[i]) for i in range(a, b)),
                      frame_id, int(stamp))
               for a, b, stamp in zip(starts[:-1], starts[1:], data['stamps'], strict=True)]
    return [RecordedWindow(int(first), int(end),
                           Prediction(ml=layouts[w * per], samples=tuple(layouts[w * per + 1:(w + 1) * per])))
            for w, (first, end) in enumerate(data['spans'])]


# What a map object can be ranked by for its AP: MapObject.confidence (as documented for users),
# or one of its two factors alone.
RANKINGS = {'confidence': lambda o: o.confidence, 'belief': lambda o: o.belief,
            'score': lambda o: o.box.score}


def walk_report(name: str, traj: Trajectory, windows: list[RecordedWindow], truth: Truth,
                settings: MapSettings, fps: float, confirm: ConfirmSettings,
                rank: str = 'confidence') -> dict:
    """One walk's figures (printed as a row by the caller), and its final map under 'scene'."""
    against_used, published_used, against_all, snapshots = [], [], [], []
    confirmation = Confirmation(confirm)
    for scene, window in replay(traj, windows, settings):
        rows, labels, scores = window.prediction.ml.arrays()
        span = int(traj.timestamps_ns[window.first]), int(traj.timestamps_ns[window.end - 1])
        shown = confirmation.confirm(window.prediction, *span).ml.arrays()
        used = truth.used_within(window.first, window.end)
        if len(used):
            against_used.append(score(rows, labels, scores, truth.boxes[used], truth.labels[used]))
            published_used.append(score(*shown, truth.boxes[used], truth.labels[used]))
        against_all.append(score(rows, labels, scores, truth.boxes, truth.labels))
        snapshots.append(snapshot(scene, window.end))
    boxes, labels, _, _ = object_arrays(scene.shown())
    confidences = np.array([RANKINGS[rank](o) for o in scene.shown()])
    every = object_arrays(scene.objects())
    every_confidence = np.array([RANKINGS[rank](o) for o in scene.objects()])
    tracks = visit_tracks(snapshots, truth, fps)
    revisited = [t for t in tracks if len(t.after_visits) > 1]
    return {
        'name': name, 'minutes': traj.duration_s / 60, 'truth': len(truth.labels), 'windows': len(windows),
        'map_shown': score(boxes, labels, confidences, truth.boxes, truth.labels),
        'map_all': score(every[0], every[1], every_confidence, truth.boxes, truth.labels),
        'window_used': mean_score(against_used), 'window_all': mean_score(against_all),
        'published_used': mean_score(published_used),
        'best_window_recall': max(s.recall25 for s in against_all),
        'duplicates': duplicates(boxes, labels, truth),
        'revisited': len(revisited), 'visits': sum(len(t.after_visits) for t in tracks),
        'switches': sum(t.switches for t in tracks), 'tracks': tracks, 'scene': scene,
    }


def print_walks(reports: list[dict]) -> None:
    """One markdown row per walk: the map beside the windows."""
    print('| walk | min | used objects | map shown / all objects | map mAP@0.25 / @0.5 | map recall@0.25 '
          '| map (all objects) mAP@0.25 | window mAP@0.25 / @0.5 vs used in it | window recall vs used '
          '| published window mAP@0.25 / recall vs used '
          '| window mAP@0.25 vs all | window recall vs all: mean / best | duplicates | revisited objects '
          '(visits) | id switches |')
    print('|' + '---|' * 15)
    for r in reports:
        m, a, wu, wa = r['map_shown'], r['map_all'], r['window_used'], r['window_all']
        pu = r['published_used']
        print(f"| {r['name']} | {r['minutes']:.1f} | {r['truth']} | {m.detections} / {a.detections} "
              f"| {m.ap25:.3f} / {m.ap50:.3f} | {m.recall25:.2f} | {a.ap25:.3f} "
              f"| {wu.ap25:.3f} / {wu.ap50:.3f} "
              f"| {wu.recall25:.2f} | {pu.ap25:.3f} / {pu.recall25:.2f} | {wa.ap25:.3f} "
              f"| {wa.recall25:.2f} / {r['best_window_recall']:.2f} "
              f"| {r['duplicates']} | {r['revisited']} ({r['visits']}) | {r['switches']} |", flush=True)


def print_beliefs(report: dict) -> None:
    """Per revisited true object: class, then id:belief after each visit ('-': not on the map)."""
    print(f"\n{report['name']}: the map on each revisited object after each visit (id:belief)")
    for track in report['tracks']:
        if len(track.after_visits) > 1:
            print(f'  {CLASSES[track.label]:>10}: ' + '  '.join(
                '-' if v is None else f'{v[0]}:{v[1]:.2f}' for v in track.after_visits))


def draw(out: Path, sample: Sample, traj: Trajectory, last: RecordedWindow, scene: SceneMap) -> None:
    """The walk's final map beside its last window's layout, every used object dashed."""
    shown = Layout(tuple(dataclasses.replace(o.box, score=o.belief) for o in scene.shown()))
    render_map(traj, shown, window_of(traj, last.first, last.end), last.prediction, out,
               truth=(sample.target_boxes, sample.target_labels), outline=sample.room_outline,
               title=f'{sample.room_kind}: the scene map of a {traj.duration_s / 60:.0f}-minute walk '
                     f'beside its last window (dashed: the {len(sample.target_items)} objects used)')
    print(f'picture written to {out}')


def shown_at_end(traj: Trajectory, predictor: Predictor, values: dict) -> tuple[int, list[str]]:
    """How many objects the map of the whole trajectory shows at the end, and their classes."""
    result = process_trajectory(traj, predictor, values, progress=False)
    shown = result.map.shown() if result.map is not None else ()
    return result.layouts, [o.label for o in shown]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('walks', nargs='*', type=Path,
                        help='dataset directories of walks (p2r generate --minutes)')
    parser.add_argument('--checkpoint', default=None, help='default: the shipped weights')
    parser.add_argument('--cache', type=Path, default=Path('/tmp/p2r_scene_eval'),
                        help='where the walks\' windows and predictions are kept between runs')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a MapSettings field for the replay, e.g. miss=0.3 (repeatable)')
    parser.add_argument('--confirm-windows', type=int, help="confirm_windows for the published windows' "
                        "figures (default: the node's)")
    parser.add_argument('--beliefs', action='store_true', help='print the belief after each visit')
    parser.add_argument('--rank', choices=sorted(RANKINGS), default='confidence',
                        help="what ranks the map's objects for its AP (default: confidence)")
    parser.add_argument('--real', type=Path, help='a directory of furniture-free real clips (.npz)')
    parser.add_argument('--demo', action='store_true', help='the Pose2Room demo trajectory')
    parser.add_argument('--picture', type=Path,
                        help="a PNG of the first walk's final map beside its last window's layout")
    args = parser.parse_args()
    values = defaults()
    if args.confirm_windows is not None:
        values['confirm_windows'] = args.confirm_windows
    overrides = {k: float(v) for k, v in (item.split('=', 1) for item in args.set)}
    settings = dataclasses.replace(make_map_settings(values), **overrides)
    predictor = Predictor.load(args.checkpoint)
    print(f'map settings: {settings}\nmap objects ranked by {args.rank} for their AP\n')
    reports = []
    for directory in args.walks:
        dataset = open_dataset(directory)
        for index in range(len(dataset)):
            sample = dataset[index]
            traj = Trajectory.from_array(sample.joints, fps=sample.fps)
            name = f'{directory.name}/{index}'
            windows = recorded(name.replace('/', '_'), traj, predictor, values, args.cache)
            reports.append(walk_report(name, traj, windows, Truth.of_sample(sample), settings, sample.fps,
                                       make_confirm_settings(values), args.rank))
            if args.picture and len(reports) == 1:
                draw(args.picture, sample, traj, windows[-1], reports[0]['scene'])
    if reports:
        print_walks(reports)
        if args.beliefs:
            for report in reports:
                print_beliefs(report)
    # The replayed settings apply to the live pipeline through the node's map_* values.
    live = {**values, **{f'map_{k}': v for k, v in overrides.items()}}
    if args.real:
        print('\n| real clips | clips | minutes | windows | objects shown at the end | per clip '
              '| per minute | classes |\n|---|---|---|---|---|---|---|---|')
        clips = sorted(args.real.glob('*.npz'))
        groups = {'long_*': [p for p in clips if p.name.startswith('long_')],
                  'the rest': [p for p in clips if not p.name.startswith('long_')]}
        for group, paths in groups.items():
            minutes, layouts, labels = 0.0, 0, []
            for path in paths:
                traj = load_trajectory(path)
                minutes += traj.duration_s / 60
                count, shown = shown_at_end(traj, predictor, live)
                layouts += count
                labels += shown
            print(f"| {group} | {len(paths)} | {minutes:.1f} | {layouts} | {len(labels)} "
                  f"| {len(labels) / max(len(paths), 1):.2f} | {len(labels) / max(minutes, 1e-9):.2f} "
                  f"| {', '.join(sorted(set(labels))) or '-'} |", flush=True)
    if args.demo:
        traj = load_trajectory(share_path('examples', DEMO), 'unity53', 'unity', 5.0)
        count, shown = shown_at_end(traj, predictor, live)
        print(f'\nPose2Room demo ({traj.duration_s:.0f} s, {count} windows): the map shows {len(shown)} '
              f'objects: {", ".join(shown) or "none"}')

if __name__ == '__main__':
    np.set_printoptions(precision=3)
    main()
