"""The `p2r` command line: offline work (generate, inspect and render data; the demo).

Every command explains itself with --help and exits 0 on success. A bad input prints one line
`p2r: error: <reason>` and exits 2, a failure of the machine (a full disk) the same line and 1,
an interruption 130 (Ctrl-C) or 143 (SIGTERM); `--debug` or P2R_DEBUG=1 adds the traceback
(core/entry.py). The entry points of p2r_node and p2r_replay live here too, so that theirs are
handled the same way from before rclpy and torch are imported.
"""

import argparse
import importlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from p2r_ros.core.entry import debugging, run_program, signals_deferred
from p2r_ros.core.files import check_outputs

if TYPE_CHECKING:  # the commands import what they need when they run, to start fast
    from p2r_ros.bags.offline import OfflineResult
    from p2r_ros.core.layout import Prediction
    from p2r_ros.core.trajectory import Trajectory
    from p2r_ros.inference.predictor import Predictor


def _generate(args: argparse.Namespace) -> None:
    from p2r_ros.synth.dataset import default_options, generate_dataset

    options = default_options(args.sequences, rooms=args.rooms, seed=args.seed, fps=args.fps,
                              rooms_per_house=args.rooms_per_house,
                              behaviour_version=args.behaviour, minutes=args.minutes)
    manifest = generate_dataset(args.out, options, workers=args.workers, force=args.force,
                                progress=not args.quiet)
    counts = manifest['counts']
    print(f'{counts["sequences"]} sequences in {counts["rooms"]} rooms written to {args.out}'
          f' ({counts["failed_sequences"]} dropped by the validity checks)')


def _dataset_card(args: argparse.Namespace) -> None:
    from p2r_ros.synth.card import write_card
    from p2r_ros.training.data import read_manifest

    root = Path(args.dataset)
    print(write_card(root, read_manifest(root)), end='')
    print(f'\nwritten to {root / "card.md"} and {root / "card.png"}')


def _render(args: argparse.Namespace) -> None:
    from p2r_ros.training.data import open_dataset
    from p2r_ros.viz import render_sample

    check_outputs([args.dataset], {'--out': args.out})
    dataset = open_dataset(args.dataset, split=args.split)
    if not 0 <= args.index < len(dataset):
        raise ValueError(f'index {args.index} out of range: the dataset has {len(dataset)} samples')
    render_sample(dataset[args.index], args.out)
    print(f'written {args.out}')


def _train(args: argparse.Namespace) -> None:
    from p2r_ros.training.train import train

    final = train(args.data, args.preset, args.out, split_level=args.split, epochs=args.epochs,
                  resume=args.resume, seed=args.seed, max_train=args.max_train,
                  max_val=args.max_val, workers=args.workers, init=args.init, lr=args.lr,
                  class_sizes_from=args.class_sizes_from, progress=not args.quiet)
    print(f'trained {args.preset} to {args.out}: final validation mAP@0.5 '
          f'{final.get("val_map@0.5", float("nan")):.3f}')


def _evaluate(args: argparse.Namespace) -> None:
    from p2r_ros.training.report import evaluate_checkpoint

    report = evaluate_checkpoint(args.checkpoint, args.data, args.split, args.out,
                                 hypotheses=args.hypotheses, seed=args.seed,
                                 limit=args.limit, progress=not args.quiet)
    print(report['markdown'], end='')


def _calibrate(args: argparse.Namespace) -> None:
    from p2r_ros.training.recalibrate import calibrate_checkpoint

    before, after, record = calibrate_checkpoint(args.checkpoint, args.data, args.out,
                                                 split=args.split, every=args.every)
    print(f'fitted on {record["proposals"]} proposals of {record["sequences"]} {args.split} '
          f'sequences: objectness = sigmoid({record["scale"]:.4f} logit + {record["shift"]:.4f})')
    print(f'\nbefore\n\n{before.markdown()}\n\nafter\n\n{after.markdown()}')
    print(f'\nwritten to {args.out}')


def _average(args: argparse.Namespace) -> None:
    from p2r_ros.training.average import average_checkpoints

    meta = average_checkpoints(args.checkpoint, args.out, data=args.data or (), max_val=args.max_val)
    if 'metrics' in meta:
        print(f'validation mAP@0.25 / mAP@0.5 on {meta["validation"]["val_sequences"]} '
              f'{meta["validation"]["split"]} sequences:')
        for name, metrics in [*((s['checkpoint'], s['metrics']) for s in meta['averaged_from']),
                              ('the mean', meta['metrics'])]:
            print(f'  {name}: {metrics["val_map@0.25"]:.3f} / {metrics["val_map@0.5"]:.3f}')
    print(f'the mean of {len(args.checkpoint)} checkpoints written to {args.out} '
          f'(uncalibrated: run p2r calibrate on it)')


def _is_bag(path: Path) -> bool:
    return path.suffix in ('.mcap', '.db3') or (path / 'metadata.yaml').is_file()


def _print_layout(prediction: 'Prediction', where: str) -> None:
    print(f'{len(prediction.ml)} boxes in the maximum-likelihood layout, {len(prediction.samples)}'
          f' sampled layouts, written to {where}')
    for box in prediction.ml.boxes:
        x, y, z = box.center
        print(f'  {box.label:<11} {box.score:.2f}  at ({x:.2f}, {y:.2f}, {z:.2f})')


def _predict(args: argparse.Namespace) -> None:
    """A layout of a recording: a bag, or a pose file longer than one window, through the node's
    pipeline on recording time (bags/offline.py); a pose file of one window at most as that one
    window. The outputs are checked against the input and each other before any work.
    """
    from p2r_ros.inference.predictor import Predictor
    from p2r_ros.streaming.params import defaults, load_params_file, make_map_settings
    from p2r_ros.streaming.scene_map import SceneMap

    source = Path(args.input)
    check_outputs([source], {'--out': args.out, '--render': args.render, '--out-bag': args.out_bag},
                  directories=('--out-bag',))
    values = load_params_file(args.params_file) if args.params_file else defaults()
    values.update({key: value for key, value in (('num_samples', args.samples),
                                                 ('sample_seed', args.seed)) if value is not None})
    _set_threads(values)
    bag = _is_bag(source)
    if args.out is None and (args.out_bag is None or not bag):
        raise ValueError('pass --out FILE.json' + (', --out-bag BAG, or both' if bag else ''))
    if args.out_bag is not None and not bag:
        raise ValueError('--out-bag needs a bag input: record the pose file with p2r to-bag first')
    traj = None if bag else _pose_file(args, source, values)
    whole = traj is not None and traj.duration_s <= values['window_s']
    if args.floor is not None and not whole:
        raise ValueError('--floor applies to a pose file of one window; longer recordings and bags '
                         'take the floor from the feet of each window, as p2r_node does')
    predictor = Predictor.load(args.checkpoint)
    truth = None
    if whole:
        prediction = predictor.predict_with_samples(traj, n=values['num_samples'],
                                                    seed=values['sample_seed'], floor=args.floor)
        window, title = traj, f'{source.name}: '
        scene = SceneMap(make_map_settings(values))
        scene.update(prediction, traj)
    else:
        result = _run_pipeline(args, source, traj, predictor, values)
        prediction, window, scene = result.last, result.last_window, result.map
        title = f'{source.name}: the last {window.duration_s:.0f} s, '
        if bag:
            from p2r_ros.bags.recording import read_ground_truth

            truth = read_ground_truth(source)
    if args.out:
        prediction.write_json(args.out, extra={'map': scene.to_dict()})
    if args.render:
        from p2r_ros.viz import render_prediction

        render_prediction(window, prediction, args.render, truth=truth, floor=args.floor,
                          title=f'{title}{len(prediction.ml)} boxes (ML), '
                                f'{len(prediction.samples)} samples')
    _print_layout(prediction, args.out or args.out_bag)
    where = f', in {args.out} under "map"' if args.out else ''
    print(f'scene map: {len(scene)} objects over the recording, {len(scene.shown())} believed '
          f'(belief >= {scene.settings.publish_above:g}){where}')


def _pose_file(args: argparse.Namespace, source: Path, values: dict) -> 'Trajectory':
    """The pose file's trajectory, if it spans the least window the node infers on."""
    from p2r_ros.inference.inputs import load_trajectory

    traj = load_trajectory(source, **_pose_file_options(args))
    if traj.duration_s < values['min_window_s']:
        raise ValueError(f'{source} spans {traj.duration_s:.1f} s, less than the '
                         f'{values["min_window_s"]:g} s p2r_node needs for a layout (min_window_s; a '
                         f'--params-file may lower it, on a model trained on 10 s and more)')
    return traj


def _run_pipeline(args: argparse.Namespace, source: Path, traj: 'Trajectory | None',
                  predictor: 'Predictor', values: dict) -> 'OfflineResult':
    """A bag (traj None) or a long pose file through the node's pipeline; what it skipped is said."""
    from p2r_ros.bags.offline import DEFAULT_BATCH, process_bag, process_trajectory

    batch = DEFAULT_BATCH if args.batch is None else args.batch
    if traj is None:
        result = process_bag(source, args.topic, predictor, values, out_bag=args.out_bag,
                             storage=args.storage, force=args.force, progress=not args.quiet,
                             workers=args.workers, batch=batch)
        what = f'{result.counters["received"]} pose messages on {args.topic}'
    else:
        print(f'{source.name} spans {traj.duration_s:.0f} s, more than one {values["window_s"]:g} s '
              f'window: it runs as p2r_node runs it, a window every '
              f'{1 / values["inference_rate_hz"]:g} s of recording time; --out gets the last '
              f"window's layout as published (its confirmed boxes) and the scene map of all windows",
              flush=True)
        result = process_trajectory(traj, predictor, values, progress=not args.quiet, batch=batch)
        what = f'{result.counters["received"]} frames'
    counts = result.counters
    rejected = {k.removeprefix('rejected_'): v for k, v in counts.items()
                if k.startswith('rejected_') and v}
    print(f'{what}, {result.layouts} layouts' + (f' written to {args.out_bag}' if args.out_bag else '')
          + (f'; skipped {sum(rejected.values())} unusable ('
             + ', '.join(f'{k} {v}' for k, v in sorted(rejected.items())) + ')' if rejected else ''))
    if result.last is None:
        raise ValueError(f'{source}: no window of {values["min_window_s"]:g} s or more'
                         + (f' on {args.topic}' if traj is None else '') + ', so no layout')
    return result


def _set_threads(values: dict) -> None:
    """Torch threads as the node's `threads` parameter says (default 1), not one per core: a
    window's operators are too small to share, and with any other load on the machine torch's
    spinning thread pool stalls on the busy core (`p2r demo` took 58 s at 2 threads beside a
    training run, 16 s at 1; docs/BENCHMARKS.md).
    """
    import torch

    torch.set_num_threads(values['threads'])


def _to_bag(args: argparse.Namespace) -> None:
    from p2r_ros.bags.recording import write_recording
    from p2r_ros.core.trajectory import Trajectory

    source = Path(args.input)
    check_outputs([source], {'--out': args.out}, directories=('--out',))
    ground_truth = None
    if source.is_dir():
        from p2r_ros.training.data import open_dataset

        if args.index is None:
            raise ValueError(f'{source} is a dataset directory: pass --index to pick a sequence')
        dataset = open_dataset(source)
        if not 0 <= args.index < len(dataset):
            raise ValueError(f'index {args.index} out of range: the dataset has {len(dataset)} samples')
        sample = dataset[args.index]
        traj = Trajectory.from_array(sample.joints, fps=sample.fps)
        ground_truth = (sample.target_boxes, sample.target_labels)
    else:
        from p2r_ros.inference.inputs import load_trajectory

        if args.index is not None:
            raise ValueError('--index picks a sequence of a dataset directory; a pose file has one')
        traj = load_trajectory(source, **_pose_file_options(args))
    stats = write_recording(args.out, traj, args.rate, storage=args.storage, ground_truth=ground_truth,
                            force=args.force)
    print(f'{stats["messages"]} messages over {stats["duration_s"]:.1f} s written to {args.out}'
          f' ({stats["bytes"] / 1e6:.2f} MB, {args.storage})')


def _demo(args: argparse.Namespace) -> None:
    """The bundled recordings through the node's pipeline: markers, JSON, pictures and a table."""
    from p2r_ros.bags.offline import process_bag
    from p2r_ros.bags.recording import read_ground_truth
    from p2r_ros.core.resources import share_path
    from p2r_ros.inference.predictor import Predictor
    from p2r_ros.messages.topics import RECORDED_POSES_TOPIC
    from p2r_ros.streaming.params import defaults
    from p2r_ros.training.report import layout_vs_truth
    from p2r_ros.viz import render_prediction, render_prediction_html

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    values = defaults()
    _set_threads(values)
    predictor = Predictor.load()
    for bag, stem in ((Path(args.bag) if args.bag else share_path('examples', 'house_30hz.mcap'), 'layout'),
                      (share_path('examples', 'pose2room_demo_5hz.mcap'), 'pose2room')):
        print(f'{bag.name}: the p2r_node pipeline on bag time ...', flush=True)
        result = process_bag(bag, RECORDED_POSES_TOPIC, predictor, values, out_bag=out / f'{stem}.mcap',
                             force=True, progress=False)
        if result.last is None:
            raise ValueError(f'{bag}: too short for a layout')
        truth = read_ground_truth(bag)
        result.last.write_json(out / f'{stem}.json', extra={'map': result.map.to_dict()})
        title = (f'{bag.name}: the last {result.last_window.duration_s:.0f} s window, '
                 f'{result.layouts} layouts over the recording')
        render_prediction(result.last_window, result.last, out / f'{stem}.png', title=title, truth=truth)
        render_prediction_html(result.last_window, result.last, out / f'{stem}.html', truth=truth)
        print(f'  {result.counters["received"]} pose messages, {result.layouts} layouts; '
              f'{out / stem}.mcap (input + markers), .json, .png, .html')
        if truth is not None:
            print('\n' + layout_vs_truth(result.last.ml, *truth))
        else:
            _print_layout(result.last, f'{out / stem}.json (no ground truth in this recording)')
        print()


def _params(args: argparse.Namespace) -> None:
    from p2r_ros.core.files import atomic_output
    from p2r_ros.streaming.params import params_file_text

    if args.out is None:
        print(params_file_text(), end='')
        return
    check_outputs([], {'--out': args.out})
    with atomic_output(args.out) as tmp:
        tmp.write_text(params_file_text())
    print(f'p2r_node parameters at their defaults written to {args.out}')


def _pose_file_options(args: argparse.Namespace) -> dict:
    """The keyword arguments of inputs.load_trajectory the pose-file flags give."""
    return dict(layout=args.layout, convention=args.convention, fps=args.fps,
                joint_map=args.joint_map, units=args.units, up_axis=args.up_axis,
                handedness=args.handedness, notes=print)


def _units(text: str) -> str | float:
    """--units: a unit name (checked by the reader, which lists them) or metres per file unit."""
    try:
        return float(text)
    except ValueError:
        return text


def _add_pose_file_arguments(parser: argparse.ArgumentParser) -> None:
    """How a pose file is read (inputs.load_trajectory): arrays, and BVH / MVNX mocap files."""
    parser.add_argument('--layout', default='smpl22', help='skeleton layout of a pose file (default smpl22)')
    parser.add_argument('--convention', default='ros', choices=('ros', 'unity'),
                        help='axes of a pose file: ros (z up, default) or unity (y up, left-handed)')
    parser.add_argument('--fps', type=float, help='frame rate of a .npy input; for a .bvh / .mvnx, '
                                                  "overrides the file's")
    mocap = parser.add_argument_group('.bvh / .mvnx motion-capture files (auto: a BVH\'s detected '
                                      "from the body, an MVNX's from its format)")
    mocap.add_argument('--joint-map', metavar='FILE',
                       help='YAML naming the file\'s joint (or a blend) for SMPL-22 joints its '
                            'names do not give, e.g. "left_foot: LeftFoot_end"')
    mocap.add_argument('--units', type=_units, default='auto', metavar='UNITS',
                       help='auto (default), m, cm, mm, inch, cmu (the CMU ASF unit, 1/0.45 inch) '
                            'or metres per file unit')
    mocap.add_argument('--up-axis', default='auto', choices=('auto', 'y', 'z'),
                       help="the file's up axis (default auto)")
    mocap.add_argument('--handedness', default='auto', choices=('auto', 'right', 'left'),
                       help="the file's axes: right-handed (most tools) or left-handed (Unity, "
                            'Unreal); default auto')


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of `p2r` and its subcommands."""
    from p2r_ros.synth.behaviour import LATEST, PROFILES

    parser = argparse.ArgumentParser(
        prog='p2r', description='Pose2Room for ROS 2: furniture layouts from human pose streams.')
    commands = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')

    gen = commands.add_parser(
        'generate', help='generate a household-activity dataset',
        description='Generate sequences of a person interacting with furniture in procedural rooms'
                    ' (docs/DATASET.md). Deterministic: the same seed gives the same bytes.')
    gen.add_argument('--out', required=True, help='output directory (must be empty or absent)')
    gen.add_argument('--sequences', type=int, required=True, help='number of sequences')
    gen.add_argument('--rooms', type=int, help='number of distinct rooms (default: 1 per 20)')
    gen.add_argument('--seed', type=int, default=0, help='random seed (default 0)')
    gen.add_argument('--workers', type=int, default=1, help='parallel processes (default 1)')
    gen.add_argument('--fps', type=float, help='stored frame rate, a divisor of 30 (default 5)')
    gen.add_argument('--rooms-per-house', type=int, default=1,
                     help='rooms of different kinds joined door to door into one floor, walked '
                          'through in one sequence (default 1)')
    gen.add_argument('--behaviour', type=int, choices=sorted(PROFILES), default=LATEST,
                     help='behaviour profile: 1 rebuilds the first datasets (every stop an '
                          'interaction), 2 adds pauses, varied seating and sparse rooms, 3 adds '
                          'squats and high reaches, 4 exercise (kicks, throws, jogging), 5 soft '
                          'knees, 6 sitting down and up with the pelvis over the feet '
                          f'(default {LATEST}; docs/DATASET.md)')
    gen.add_argument('--minutes', type=float, default=0.0,
                     help='each sequence a walk of this many minutes through its house, scripts '
                          'chained end to start, rooms revisited (default 0: one script each; '
                          'docs/DATASET.md)')
    gen.add_argument('--force', action='store_true', help='replace a non-empty output directory')
    gen.add_argument('--quiet', action='store_true', help='no progress bar')
    gen.set_defaults(run=_generate)

    card = commands.add_parser(
        'dataset-card', help='print and write the statistics of a dataset',
        description='Print the dataset statistics beside the paper\'s and write card.md and'
                    ' card.png into the dataset directory.')
    card.add_argument('dataset', help='dataset directory')
    card.set_defaults(run=_dataset_card)

    render = commands.add_parser(
        'render', help='draw one sample top-down and from the side',
        description='Draw a sample: room, furniture, labelled targets, the trajectory coloured by'
                    ' time and the skeleton at each interaction.')
    render.add_argument('dataset', help='dataset directory')
    render.add_argument('index', type=int, help='sample index within the split')
    render.add_argument('--out', required=True, help='output PNG')
    render.add_argument('--split', help='split such as s1/test (default: all samples)')
    render.set_defaults(run=_render)

    tr = commands.add_parser(
        'train', help='train P2R-Net on a generated dataset',
        description='Train a model preset; validation mAP after every epoch, best and last'
                    ' checkpoints (safetensors + JSON) in --out. CUDA when available; torchrun'
                    ' for several GPUs.')
    tr.add_argument('--data', required=True, action='append',
                    help='dataset directory (p2r generate); repeat it to train on several '
                         'datasets pooled, each by its own split')
    tr.add_argument('--preset', default='small', help='model preset: small (default) or paper')
    tr.add_argument('--out', required=True, help='run directory, e.g. runs/NAME')
    tr.add_argument('--split', default='s1', help='split level to train on: s1 (default) or s2')
    tr.add_argument('--epochs', type=int, help="number of epochs (default: the preset's)")
    tr.add_argument('--resume', action='store_true', help='continue the run in --out')
    tr.add_argument('--init', help='start from these weights (e.g. p2r_ros/weights/p2r_small)'
                                   ' with a fresh optimiser and schedule')
    tr.add_argument('--lr', type=float, help="starting learning rate (default: the preset's); "
                                             'e.g. a fine-tune from --init without the 1e-3 epochs')
    tr.add_argument('--class-sizes-from', metavar='CHECKPOINT',
                    help="validate with and record this checkpoint's class sizes instead of the"
                         " training data's (a short fine-tune on a narrow dataset keeps the"
                         " furniture its start decoded)")
    tr.add_argument('--seed', type=int, default=0, help='random seed')
    tr.add_argument('--max-train', type=int,
                    help='use at most this many training sequences of each dataset')
    tr.add_argument('--max-val', type=int,
                    help='use at most this many validation sequences of each dataset')
    tr.add_argument('--workers', type=int, default=0, help='data loader processes (default 0)')
    tr.add_argument('--quiet', action='store_true', help='no progress bars')
    tr.set_defaults(run=_train)

    ev = commands.add_parser(
        'evaluate', help="score a checkpoint on a split: the paper's tables",
        description='Per-class AP@0.5, mAP@0.5 and @0.25 of the maximum-likelihood layout with'
                    ' their 90 % bootstrap intervals (test sequences drawn by room), MMD and TMD'
                    ' over sampled hypotheses; writes JSON and markdown.')
    ev.add_argument('--checkpoint', required=True, help='checkpoint NAME(.json|.safetensors)')
    ev.add_argument('--data', required=True, help='dataset directory')
    ev.add_argument('--split', default='s1', choices=('s1', 's2'), help='split level (test part)')
    ev.add_argument('--out', help='output stem: writes OUT.json and OUT.md')
    ev.add_argument('--hypotheses', type=int, default=10, help='sampled layouts for MMD and TMD')
    ev.add_argument('--seed', type=int, default=0, help='seed of the sampled layouts and the intervals')
    ev.add_argument('--limit', type=int, help='evaluate at most this many sequences')
    ev.add_argument('--quiet', action='store_true', help='no progress bars')
    ev.set_defaults(run=_evaluate)

    cal = commands.add_parser(
        'calibrate', help="fit a checkpoint's objectness calibration on validation windows",
        description='Fit sigmoid(scale * logit(objectness) + shift) to whether each proposal is'
                    ' at a true object (IoU 0.1), on validation sequences cut into the node\'s'
                    ' 120 s windows, and write a checkpoint with the same tensors and the fitted'
                    ' map in its decode settings; prints the reliability tables before and after.')
    cal.add_argument('--checkpoint', required=True, help='checkpoint NAME(.json|.safetensors)')
    cal.add_argument('--data', required=True, help='dataset directory')
    cal.add_argument('--split', default='s1/val', help='split part to fit on (default s1/val)')
    cal.add_argument('--every', type=int, default=1, help='use every n-th sequence (default 1)')
    cal.add_argument('--out', required=True, help='the calibrated checkpoint NAME')
    cal.set_defaults(run=_calibrate)

    avg = commands.add_parser(
        'average', help='average the weights of fine-tunes of one network',
        description='Write a checkpoint whose weights are the mean of the given ones (the same'
                    ' preset and network, e.g. fine-tunes from one start): its JSON is the first'
                    ' one\'s with an averaged_from record, without that one\'s training history,'
                    ' metrics and calibration, so calibrate it next. With --data, the mean and'
                    ' each source are validated as p2r train validates.')
    avg.add_argument('--checkpoint', action='append', required=True,
                     help='a checkpoint NAME(.json|.safetensors); give it twice or more')
    avg.add_argument('--data', action='append',
                     help="validate the mean and each checkpoint on this dataset's validation part"
                          ' (repeat it for several, as p2r train); the mean records its own metrics')
    avg.add_argument('--max-val', type=int,
                     help='use at most this many validation sequences of each dataset')
    avg.add_argument('--out', required=True, help='the averaged checkpoint NAME')
    avg.set_defaults(run=_average)

    pr = commands.add_parser(
        'predict', help='infer the furniture layout of a pose recording',
        description='Predict the maximum-likelihood layout and sampled layouts of a recording:'
                    ' .npy (T, J, 3) with --fps, or .npz with joints, fps or timestamps_ns and'
                    ' optional joint_names, a .bvh or Xsens .mvnx motion-capture file (joints'
                    ' mapped onto SMPL-22 by name; units, up axis and floor detected), or a bag.'
                    ' A bag, and a pose file longer than the window (120 s), run through'
                    ' p2r_node\'s window and timer logic on recording time; a pose file of one'
                    ' window at most is that window, and one shorter than min_window_s (10 s) is'
                    ' refused, as the node infers on none. Output'
                    ' coordinates are REP 103.')
    pr.add_argument('input', help='.npy, .npz, .bvh or .mvnx recording, or a rosbag2 bag (directory, '
                                  '.mcap, .db3)')
    pr.add_argument('--out', help='output JSON (for a bag or a long file: the layout of its last '
                                  'window as p2r_node publishes it, its confirmed boxes)')
    pr.add_argument('--topic', default='/skeleton/poses',
                    help='bag: the pose topic (default /skeleton/poses)')
    pr.add_argument('--out-bag', help='bag: write its topics plus the layout markers to this bag '
                    '(a directory, or a single .mcap file)')
    pr.add_argument('--params-file', help='p2r_node parameters of the pipeline: window, rate, '
                                          'samples (default: the node defaults)')
    pr.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'),
                    help='bag: storage of --out-bag (default mcap)')
    pr.add_argument('--force', action='store_true', help='bag: replace an existing --out-bag')
    pr.add_argument('--workers', type=int, default=1,
                    help='bag: inference processes (default 1; the output is the same)')
    pr.add_argument('--batch', type=int,
                    help='bag or long file: windows per encoder pass (default 8; the output is the '
                         'same up to float rounding)')
    pr.add_argument('--quiet', action='store_true', help='no progress bar')
    _add_pose_file_arguments(pr)
    pr.add_argument('--samples', type=int,
                    help="sampled layouts (default: the parameters' num_samples, 10)")
    pr.add_argument('--seed', type=int, help="seed of the sampled layouts (default: the parameters' "
                                             'sample_seed, 0)')
    pr.add_argument('--floor', type=float, help='floor height (default: estimated from the feet)')
    pr.add_argument('--checkpoint', help='checkpoint (default: the shipped weights)')
    pr.add_argument('--render', help='also draw the layout over the trajectory into this PNG')
    pr.set_defaults(run=_predict)

    bag = commands.add_parser(
        'to-bag', help='record a pose sequence as a rosbag2 bag',
        description='Write a pose sequence as one geometry_msgs/PoseArray per frame on /skeleton/poses,'
                    ' resampled to --rate; a dataset sequence (with --index) also gets its ground-truth'
                    ' boxes as a MarkerArray on /p2r/ground_truth every 2 s.')
    bag.add_argument('input', help='dataset directory (with --index), or a .npy / .npz / .bvh / .mvnx '
                                   'recording')
    bag.add_argument('--out', required=True,
                     help='output bag: a directory, or a single .mcap file (--storage mcap)')
    bag.add_argument('--index', type=int, help='sequence index within a dataset directory')
    bag.add_argument('--rate', type=float, default=30.0, help='message rate in Hz (default 30)')
    bag.add_argument('--storage', default='mcap', choices=('mcap', 'sqlite3'),
                     help='rosbag2 storage (default mcap)')
    _add_pose_file_arguments(bag)
    bag.add_argument('--force', action='store_true', help='replace an existing output bag')
    bag.set_defaults(run=_to_bag)

    demo = commands.add_parser(
        'demo', help='show what p2r_ros does on the bundled recordings',
        description='Run the bundled recordings (a generated two-room flat at 30 Hz with its ground truth,'
                    ' and the Pose2Room paper\'s own demo trajectory) through the p2r_node pipeline'
                    ' on bag time, write the markers, layouts and pictures to --out, and table the'
                    ' detected objects against the ground truth.')
    demo.add_argument('--out', default='out/demo', help='output directory (default out/demo)')
    demo.add_argument('--bag', help='another recording with ground truth instead of the flat')
    demo.set_defaults(run=_demo)

    params = commands.add_parser(
        'params', help="write p2r_node's parameter file, every parameter at its default",
        description='Print (or write to --out) a ROS parameter file for p2r_node with every parameter at'
                    ' its default and what it is for: config/p2r_node.yaml is this output, and it is the'
                    ' place to start an own configuration from.')
    params.add_argument('--out', help='write the file here instead of printing it')
    params.set_defaults(run=_params)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `p2r` console script: exit code 0, 2 for bad input, 1 for a failure of
    the machine, 130 / 143 when interrupted (core/entry.py).
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = debugging(argv)
    args = build_parser().parse_args(argv)
    return run_program(lambda: args.run(args), debug)


def node_main(argv: list[str] | None = None) -> int:
    """Entry point of `p2r_node`: signals and errors are handled from before rclpy and torch load,
    so a Ctrl-C during start-up exits 0 like one later on.
    """
    return _ros_program('p2r_ros.ros.node', argv)


def replay_main(argv: list[str] | None = None) -> int:
    """Entry point of `p2r_replay`, handled as p2r_node's."""
    return _ros_program('p2r_ros.ros.replay', argv)


def _ros_program(module: str, argv: list[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = debugging(argv)

    def body() -> int:
        with signals_deferred():  # a signal during torch's import would abort the process
            program = importlib.import_module(module)
        return program.main(argv)

    return run_program(body, debug, interrupted_code=0)


if __name__ == '__main__':
    sys.exit(main())
