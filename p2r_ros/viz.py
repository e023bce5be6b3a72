"""Pictures of samples: a top-down and a side view of a room, its furniture and the person in it."""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only: no display on robots, CI or servers
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402

from p2r_ros.classes import CLASS_COLORS  # noqa: E402
from p2r_ros.data import Sample  # noqa: E402
from p2r_ros.files import atomic_output  # noqa: E402
from p2r_ros.geometry import bev_corners  # noqa: E402
from p2r_ros.layout import Prediction  # noqa: E402
from p2r_ros.skeleton import BONES, ROOT  # noqa: E402
from p2r_ros.synth.scene import ACTIONS  # noqa: E402
from p2r_ros.trajectory import Trajectory  # noqa: E402

CLUTTER_COLOR = (0.82, 0.82, 0.82)


def interaction_frames(active_item: np.ndarray) -> list[int]:
    """The middle frame of every contiguous run with an active object."""
    active = np.asarray(active_item)
    starts = np.flatnonzero((active >= 0) & np.r_[True, active[1:] != active[:-1]])
    frames = []
    for start in starts:
        end = start
        while end + 1 < len(active) and active[end + 1] == active[start]:
            end += 1
        frames.append(int((start + end) // 2))
    return frames


def _draw_skeleton(ax: plt.Axes, joints: np.ndarray, axes: tuple[int, int], color: str) -> None:
    segments = [joints[[p, c]][:, axes] for p, c in BONES]
    ax.add_collection(LineCollection(segments, colors=color, linewidths=1.2, zorder=5))


def render_sample(sample: Sample, out: str | Path, title: str | None = None) -> None:
    """Write a PNG: top-down (room, furniture, labelled targets, time-coloured path) and side view."""
    fig, (top, side) = plt.subplots(1, 2, figsize=(14, 6.5), gridspec_kw={'width_ratios': [1, 1.3]})
    targets = set(int(i) for i in sample.target_items)
    outline = np.asarray(sample.room_outline)
    top.add_patch(Polygon(outline, closed=True, fill=False, edgecolor='black', linewidth=2))
    corners = bev_corners(sample.furniture_boxes) if len(sample.furniture_boxes) else []
    order = sorted(range(len(corners)), key=lambda i: i in targets)  # targets on top
    for i in order:
        label = sample.furniture_labels[i]
        is_target = i in targets
        color = CLASS_COLORS.get(label, CLUTTER_COLOR)
        top.add_patch(Polygon(corners[i], closed=True, facecolor=color,
                              alpha=0.85 if is_target else 0.3,
                              edgecolor='black' if is_target else 'grey',
                              linewidth=1.5 if is_target else 0.5, zorder=2 if is_target else 1))
        if is_target:
            k = list(sample.target_items).index(i)
            top.annotate(f'{k + 1}. {label}\n{sample.target_interactions[k]}',
                         corners[i].mean(axis=0), fontsize=7, ha='center', va='center', zorder=6)
    pelvis = sample.joints[:, ROOT]
    t = np.arange(len(pelvis)) / sample.fps
    path = top.scatter(pelvis[:, 0], pelvis[:, 1], c=t, cmap='viridis', s=6, zorder=4)
    fig.colorbar(path, ax=top, label='time (s)', shrink=0.8)
    frames = interaction_frames(sample.active_item)
    for f in frames:
        _draw_skeleton(top, sample.joints[f], (0, 1), 'crimson')
        _draw_skeleton(side, sample.joints[f], (0, 2), 'crimson')
    side.scatter(pelvis[:, 0], pelvis[:, 2], c=t, cmap='viridis', s=4)
    for i in sorted(targets):
        box = sample.furniture_boxes[i]
        half = np.abs(bev_corners(box[None])[0, :, 0] - box[0]).max()
        side.add_patch(plt.Rectangle((box[0] - half, box[2] - box[5] / 2), 2 * half, box[5],
                                     facecolor=CLASS_COLORS.get(sample.furniture_labels[i],
                                                                CLUTTER_COLOR),
                                     alpha=0.35, edgecolor='black', linewidth=0.6))
    xmin, ymin = outline.min(axis=0) - 0.3
    xmax, ymax = outline.max(axis=0) + 0.3
    top.set(xlim=(xmin, xmax), ylim=(ymin, ymax), aspect='equal', xlabel='x (m)', ylabel='y (m)',
            title='top-down')
    side.set(xlim=(xmin, xmax), ylim=(-0.05, 2.2), aspect='equal', xlabel='x (m)', ylabel='z (m)',
             title='side (looking along +y)')
    side.axhline(0.0, color='black', linewidth=1)
    seconds = len(sample.joints) / sample.fps
    actions = ', '.join(sorted({ACTIONS[a] for a in np.unique(sample.action)}))
    fig.suptitle(title or f'sequence {sample.sequence_id} in {sample.room_id} ({sample.room_kind}),'
                 f' {seconds:.0f} s at {sample.fps:g} fps, {len(targets)} targets; actions: {actions}',
                 fontsize=10)
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=110)
    plt.close(fig)


def stop_frames(pelvis: np.ndarray, times_s: np.ndarray, speed: float = 0.15,
                min_s: float = 1.5) -> list[int]:
    """Middle frames of the stretches where the pelvis moves slower than `speed` for `min_s`."""
    step = np.linalg.norm(np.diff(pelvis[:, :2], axis=0), axis=-1) / np.diff(times_s)
    slow = np.r_[step < speed, False]
    frames, start = [], None
    for i, is_slow in enumerate(slow):
        if is_slow and start is None:
            start = i
        elif not is_slow and start is not None:
            if times_s[i] - times_s[start] >= min_s:
                frames.append((start + i) // 2)
            start = None
    return frames


def render_prediction(traj: Trajectory, prediction: Prediction, out: str | Path,
                      title: str = '', truth: Sample | None = None) -> None:
    """Write a PNG of a prediction: top-down and side views of the trajectory coloured by time,
    skeletons where the person stops, labelled maximum-likelihood boxes, faint sampled layouts,
    and the ground truth dashed when known.
    """
    fig, (top, side) = plt.subplots(1, 2, figsize=(14, 6.5), gridspec_kw={'width_ratios': [1, 1.3]})
    joints = np.where(traj.mask[..., None], traj.joints, np.nan)
    pelvis = joints[:, ROOT]
    t = traj.times_s
    for sample in prediction.samples:
        rows, _, _ = sample.arrays()
        for box, corners in zip(sample.boxes, bev_corners(rows) if len(rows) else [], strict=True):
            top.add_patch(Polygon(corners, closed=True, fill=False, linewidth=0.8, alpha=0.25,
                                  edgecolor=CLASS_COLORS[box.label]))
    if truth is not None:
        for corners, label in zip(bev_corners(truth.target_boxes), truth.target_labels, strict=True):
            top.add_patch(Polygon(corners, closed=True, fill=False, linestyle='--', linewidth=1.4,
                                  edgecolor=CLASS_COLORS.get(label, CLUTTER_COLOR)))
    rows, _, _ = prediction.ml.arrays()
    for box, corners in zip(prediction.ml.boxes, bev_corners(rows) if len(rows) else [],
                            strict=True):
        color = CLASS_COLORS[box.label]
        top.add_patch(Polygon(corners, closed=True, facecolor=color, alpha=0.55, edgecolor='black',
                              linewidth=1.2, zorder=3))
        top.annotate(f'{box.label} {box.score:.2f}', corners.mean(axis=0), fontsize=7,
                     ha='center', va='center', zorder=6)
        half = np.abs(corners[:, 0] - box.center[0]).max()
        side.add_patch(plt.Rectangle((box.center[0] - half, box.center[2] - box.size[2] / 2),
                                     2 * half, box.size[2], facecolor=color, alpha=0.35,
                                     edgecolor='black', linewidth=0.6))
    path = top.scatter(pelvis[:, 0], pelvis[:, 1], c=t, cmap='viridis', s=6, zorder=4)
    fig.colorbar(path, ax=top, label='time (s)', shrink=0.8)
    side.scatter(pelvis[:, 0], pelvis[:, 2], c=t, cmap='viridis', s=4)
    finite = np.isfinite(pelvis[:, 0])
    for f in stop_frames(pelvis[finite], t[finite]):
        frame = np.flatnonzero(finite)[f]
        _draw_skeleton(top, joints[frame], (0, 1), 'crimson')
        _draw_skeleton(side, joints[frame], (0, 2), 'crimson')
    lo = np.nanmin(pelvis[:, :2], axis=0) - 1.5
    hi = np.nanmax(pelvis[:, :2], axis=0) + 1.5
    floor = float(np.nanmin(joints[..., 2]))
    top.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect='equal', xlabel='x (m)',
            ylabel='y (m)', title='top-down: ML boxes filled, samples faint, truth dashed')
    side.set(xlim=(lo[0], hi[0]), ylim=(floor - 0.05, floor + 2.2), aspect='equal',
             xlabel='x (m)', ylabel='z (m)', title='side (looking along +y)')
    fig.suptitle(title or f'{len(prediction.ml)} boxes in the maximum-likelihood layout, '
                 f'{len(prediction.samples)} sampled layouts, {traj.duration_s:.0f} s', fontsize=10)
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=110)
    plt.close(fig)


def plot_history(history: list[dict], out: str | Path) -> None:
    """Training curves of a run: the loss terms per epoch, and validation mAP."""
    fig, (loss_ax, map_ax) = plt.subplots(1, 2, figsize=(12, 4.5))
    epochs = [entry['epoch'] + 1 for entry in history]
    for term in history[0]['loss'] if history else []:
        loss_ax.plot(epochs, [entry['loss'][term] for entry in history], marker='o',
                     linewidth=2.5 if term == 'total' else 1.2, label=term)
    loss_ax.set(xlabel='epoch', ylabel='mean training loss', yscale='log', title='training loss')
    loss_ax.legend(fontsize=8)
    for key in ('val_map@0.25', 'val_map@0.5'):
        map_ax.plot(epochs, [100 * entry[key] for entry in history], marker='o',
                    label=key.replace('val_', ''))
    map_ax.set(xlabel='epoch', ylabel='validation mAP (%)', title='validation mAP (ML layout)')
    map_ax.legend()
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=100)
    plt.close(fig)
