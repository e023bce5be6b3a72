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
from p2r_ros.skeleton import BONES, ROOT  # noqa: E402
from p2r_ros.synth.scene import ACTIONS  # noqa: E402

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
