"""Pictures of samples and predictions: a room, its furniture and the person in it, seen from above,
in a three-quarter 3D view, or as an interactive HTML page.
"""

import html
import json
from dataclasses import dataclass
from numbers import Real
from pathlib import Path
from string import Template

import matplotlib

matplotlib.use('Agg')  # files only: no display on robots, CI or servers
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import colormaps  # noqa: E402
from matplotlib.collections import LineCollection, PolyCollection  # noqa: E402
from matplotlib.colors import Normalize, to_hex  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from matplotlib.patches import Polygon  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from p2r_ros.core.actions import ACTIONS  # noqa: E402
from p2r_ros.core.classes import CLASS_COLORS  # noqa: E402
from p2r_ros.core.files import atomic_output  # noqa: E402
from p2r_ros.core.geometry import bev_corners, box_corners, check_boxes  # noqa: E402
from p2r_ros.core.layout import Layout, Prediction  # noqa: E402
from p2r_ros.core.skeleton import BONES, ROOT  # noqa: E402
from p2r_ros.core.trajectory import Trajectory  # noqa: E402
from p2r_ros.inference.preprocess import estimate_floor, fill_missing  # noqa: E402
from p2r_ros.training.data import Sample  # noqa: E402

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


def _bone_segments(joints: np.ndarray) -> np.ndarray:
    """(K, 2, 3) bones of (S, 22, 3) skeletons, leaving out every bone with a missing end."""
    segments = joints[:, np.array(BONES)].reshape(-1, 2, 3)
    return segments[np.isfinite(segments).all(axis=(1, 2))]


def _draw_skeleton(ax: plt.Axes, joints: np.ndarray, axes: tuple[int, int], color: str) -> None:
    segments = _bone_segments(joints[None])[..., list(axes)]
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


# Box edges and faces as indices into box_corners' eight corners: the bottom face 0-3 and the top
# face 4-7 run the same way round, so corner k + 4 is straight above corner k.
_BOX_EDGES = np.array([(k, (k + 1) % 4) for k in range(4)] + [(k + 4, (k + 1) % 4 + 4) for k in range(4)]
                      + [(k, k + 4) for k in range(4)])
_BOX_FACES = np.array([[0, 1, 2, 3], [4, 5, 6, 7]]
                      + [[k, (k + 1) % 4, (k + 1) % 4 + 4, k + 4] for k in range(4)])
# Room left around the path: the top-down view shows where the person could have reached, the 3D
# view stays close so that the skeletons and boxes are large enough to read.
_TOP_MARGIN_M = 1.5
_VIEW3D_MARGIN_M = 0.5
# Below this the 3D view would squash a standing person: the vertical range always holds 2 m.
_MIN_HEIGHT_M = 2.0

# (N, 7) boxes and their N labels: ground truth as the dataset and the recordings carry it.
Boxes = tuple[np.ndarray, list[str]]


def _color(label: str) -> tuple[float, float, float]:
    return CLASS_COLORS.get(label, CLUTTER_COLOR)


def _colors(labels: list[str], alpha: float | None = None) -> np.ndarray:
    """(N, 3) colours of labels, or (N, 4) with an alpha; (0, 3 or 4) for none."""
    rgb = np.array([_color(label) for label in labels]).reshape(-1, 3)
    return rgb if alpha is None else np.c_[rgb, np.full(len(rgb), alpha)]


def _floor_corners(lo: np.ndarray, hi: np.ndarray, z: float) -> np.ndarray:
    """(4, 3) corners of the floor rectangle under a view from lo to hi."""
    return np.array([(lo[0], lo[1], z), (hi[0], lo[1], z), (hi[0], hi[1], z), (lo[0], hi[1], z)])


def _box_edges(rows: np.ndarray) -> np.ndarray:
    """(12 N, 2, 3) edge segments of (N, 7) boxes, box by box."""
    return box_corners(rows)[:, _BOX_EDGES].reshape(-1, 2, 3)


def _check_truth(truth: Boxes | None) -> Boxes:
    if truth is None:
        return np.zeros((0, 7)), []
    if not isinstance(truth, tuple | list) or len(truth) != 2:
        raise ValueError(f'truth must be a (boxes, labels) pair, got {type(truth).__name__}')
    boxes, labels = truth
    try:
        rows = np.asarray(boxes, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError('truth boxes must be a numeric (N, 7) array') from None
    rows = np.zeros((0, 7)) if rows.shape == (0,) else check_boxes(rows, 'truth boxes')
    if not isinstance(labels, list | tuple | np.ndarray) or not all(isinstance(n, str) for n in labels):
        raise ValueError('truth labels must be a list of class or clutter names')
    if len(labels) != len(rows):
        raise ValueError(f'truth has {len(rows)} boxes but {len(labels)} labels')
    return rows, list(labels)


def _layout_boxes(layout: Layout) -> Boxes:
    return layout.arrays()[0], [box.label for box in layout.boxes]


@dataclass(frozen=True)
class _Scene:
    """What both renderers draw, checked once: joints are NaN where the source did not see them."""

    joints: np.ndarray  # (T, 22, 3) float64
    times_s: np.ndarray  # (T,)
    stops: list[int]  # frames where the person stood still long enough to interact
    floor: float
    ml: Boxes
    scores: np.ndarray
    samples: list[Boxes]
    truth: Boxes

    @property
    def pelvis(self) -> np.ndarray:
        """(T, 3) pelvis path, NaN where it is missing."""
        return self.joints[:, ROOT]

    @property
    def duration_s(self) -> float:
        """Length of the colour scale; a single frame still gets a non-empty one."""
        return float(self.times_s[-1]) or 1.0

    def sample_boxes(self) -> Boxes:
        """Every sampled layout's boxes in one array, for drawing them in one collection."""
        rows = np.concatenate([np.zeros((0, 7))] + [rows for rows, _ in self.samples])
        return rows, [label for _, labels in self.samples for label in labels]

    def extent(self, margin: float) -> tuple[np.ndarray, np.ndarray]:
        """(3,) lower and upper corners of a view of the path (plus margin), ML and truth boxes.

        Sampled boxes may stray far from the rest and are left out, so that they never shrink it.
        """
        pelvis = self.pelvis[np.isfinite(self.pelvis).all(axis=1)]
        lo, hi = pelvis.min(axis=0) - margin, pelvis.max(axis=0) + margin
        points = np.concatenate([self.joints[np.isfinite(self.joints).all(axis=-1)]]
                                + [box_corners(rows).reshape(-1, 3) for rows in (self.ml[0], self.truth[0])])
        lo[:2] = np.minimum(lo[:2], points[:, :2].min(axis=0) - 0.3)
        hi[:2] = np.maximum(hi[:2], points[:, :2].max(axis=0) + 0.3)
        lo[2] = min(self.floor, float(points[:, 2].min()))
        hi[2] = max(self.floor + _MIN_HEIGHT_M, float(points[:, 2].max()) + 0.1)
        return lo, hi


def _scene(traj: Trajectory, prediction: Prediction, truth: Boxes | None, floor: float | None) -> _Scene:
    if not isinstance(traj, Trajectory):
        raise ValueError(f'traj must be a Trajectory, got {type(traj).__name__}')
    if not isinstance(prediction, Prediction):
        raise ValueError(f'prediction must be a Prediction, got {type(prediction).__name__}')
    truth_boxes = _check_truth(truth)
    present = np.flatnonzero(traj.mask[:, ROOT])
    if not len(present):
        raise ValueError('the pelvis is missing in every frame: there is no path to draw')
    if floor is None:
        floor = estimate_floor(fill_missing(traj.joints, traj.mask), traj.mask)
    elif not isinstance(floor, Real) or not np.isfinite(floor):
        raise ValueError(f'floor must be a finite height in metres, got {floor!r}')
    joints = np.where(traj.mask[..., None], traj.joints, np.nan).astype(np.float64)
    times = traj.times_s
    stops = [int(present[f]) for f in stop_frames(joints[present, ROOT], times[present])]
    return _Scene(joints=joints, times_s=times, stops=stops, floor=float(floor),
                  ml=_layout_boxes(prediction.ml), scores=prediction.ml.arrays()[2],
                  samples=[_layout_boxes(s) for s in prediction.samples], truth=truth_boxes)


def _draw_top(fig: Figure, ax: plt.Axes, scene: _Scene) -> None:
    """Top-down: ML boxes filled and labelled, samples faint, truth dashed, the path by time."""
    rows, labels = scene.sample_boxes()
    ax.add_collection(PolyCollection(bev_corners(rows), facecolors='none', linewidths=0.8, alpha=0.25,
                                     edgecolors=_colors(labels), zorder=1))
    rows, labels = scene.truth
    ax.add_collection(PolyCollection(bev_corners(rows), facecolors='none', linestyles='--',
                                     linewidths=1.4, edgecolors=_colors(labels), zorder=2))
    rows, labels = scene.ml
    corners = bev_corners(rows)
    ax.add_collection(PolyCollection(corners, facecolors=_colors(labels, 0.55), edgecolors='black',
                                     linewidths=1.2, zorder=3))
    for footprint, label, score in zip(corners, labels, scene.scores, strict=True):
        ax.annotate(f'{label} {score:.2f}', footprint.mean(axis=0), fontsize=7, ha='center',
                    va='center', zorder=6)
    norm = Normalize(0.0, scene.duration_s)
    path = ax.scatter(scene.pelvis[:, 0], scene.pelvis[:, 1], c=scene.times_s, cmap='viridis',
                      norm=norm, s=6, zorder=4)
    fig.colorbar(path, ax=ax, label='time (s)', shrink=0.8)
    bones = _bone_segments(scene.joints[scene.stops])
    ax.add_collection(LineCollection(bones[..., :2], colors='crimson', linewidths=1.2, zorder=5))
    lo, hi = scene.extent(_TOP_MARGIN_M)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), aspect='equal', xlabel='x (m)',
           ylabel='y (m)', title='top-down: ML boxes filled, samples faint, truth dashed')


def _draw_3d(ax: plt.Axes, scene: _Scene) -> None:
    """Three-quarter view: boxes as translucent solids over a floor, the path and the skeletons.

    The axes draw in insertion order (computed_zorder=False): mplot3d's depth sort of whole
    collections puts the floor over the path from some angles, and hides the path in the boxes.
    The limits are set here, so no collection updates them (an empty one could not).
    """
    lo, hi = scene.extent(_VIEW3D_MARGIN_M)
    layers = [Poly3DCollection([_floor_corners(lo, hi, scene.floor)], edgecolors='none',
                               facecolors=(0.88, 0.88, 0.88, 0.6))]
    for (rows, labels), style, width, alpha in ((scene.sample_boxes(), '-', 0.6, 0.25),
                                                (scene.truth, '--', 1.2, 1.0)):
        layers.append(Line3DCollection(_box_edges(rows), linestyles=style, linewidths=width, alpha=alpha,
                                       colors=np.repeat(_colors(labels), 12, axis=0)))
    rows, labels = scene.ml
    layers.append(Poly3DCollection(box_corners(rows)[:, _BOX_FACES].reshape(-1, 4, 3), edgecolors='black',
                                   linewidths=0.6, facecolors=np.repeat(_colors(labels, 0.3), 6, axis=0)))
    segments = np.stack([scene.pelvis[:-1], scene.pelvis[1:]], axis=1)
    finite = np.isfinite(segments).all(axis=(1, 2))
    path = Line3DCollection(segments[finite], cmap='viridis', norm=Normalize(0.0, scene.duration_s),
                            linewidths=1.5)
    path.set_array(scene.times_s[1:][finite])
    layers += [path, Line3DCollection(_bone_segments(scene.joints[scene.stops]), colors='crimson',
                                      linewidths=1.2)]
    for layer in layers:
        ax.add_collection3d(layer, autolim=False)
    for row, label in zip(rows, labels, strict=True):
        ax.text(row[0], row[1], row[2] + row[5] / 2 + 0.05, label, fontsize=7, ha='center')
    ax.view_init(elev=30, azim=-60)
    ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]), zlim=(lo[2], hi[2]), xlabel='x (m)',
           ylabel='y (m)', zlabel='z (m)', title='three-quarter view')
    ax.set_box_aspect(hi - lo, zoom=1.2)


def _summary(traj: Trajectory, prediction: Prediction) -> str:
    return (f'{len(prediction.ml)} boxes in the maximum-likelihood layout, {len(prediction.samples)} '
            f'sampled layouts, {traj.duration_s:.0f} s')


def render_prediction(traj: Trajectory, prediction: Prediction, out: str | Path, title: str = '',
                      truth: Boxes | None = None, *, floor: float | None = None) -> None:
    """Write a PNG of a prediction, top-down and in 3D, to judge it against the motion at a glance.

    Both views show the path coloured by time, skeletons where the person stops (interactions
    happen there), the labelled maximum-likelihood boxes, the sampled layouts faint (their
    spread is the model's uncertainty) and the ground truth (boxes, labels) dashed when known;
    labels outside CLASSES are clutter and drawn grey. `floor` is the floor height the prediction
    used; by default it is estimated from the feet, as the predictor does.
    """
    scene = _scene(traj, prediction, truth, floor)
    fig = Figure(figsize=(15, 6.5))
    grid = fig.add_gridspec(1, 2, width_ratios=(1, 1.4))
    top = fig.add_subplot(grid[0])
    view = fig.add_subplot(grid[1], projection='3d', computed_zorder=False)
    _draw_top(fig, top, scene)
    _draw_3d(view, scene)
    fig.suptitle(title or _summary(traj, prediction), fontsize=10)
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=110)


def render_map(traj: Trajectory, scene_map: Layout, window: Trajectory, prediction: Prediction,
               out: str | Path, truth: Boxes | None = None, outline: np.ndarray | None = None,
               title: str = '') -> None:
    """Write a PNG of a scene map over a whole recording beside the last window's layout, both
    top-down on the same axes: what the map remembers against what one window sees.

    The map's objects are drawn as ML boxes, their score the belief (as p2r/scene shows them);
    `truth` (every object used, dashed) and the floor `outline` (P, 2) go on both sides.
    """
    fig = Figure(figsize=(17, 7.5))
    panels = ((traj, Prediction(scene_map, ()), f'scene map at the end: {len(scene_map)} objects '
               f'shown (belief), path of all {traj.duration_s / 60:.0f} min'),
              (window, prediction, f'last window: {len(prediction.ml)} boxes (score), its '
               f'{window.duration_s:.0f} s of path'))
    axes, extents = [], []
    for k, (path, shown, name) in enumerate(panels):
        ax = fig.add_subplot(1, 2, k + 1)
        scene = _scene(path, shown, truth, None)
        _draw_top(fig, ax, scene)
        if outline is not None:
            ax.add_patch(Polygon(outline, closed=True, fill=False, edgecolor='dimgray', linewidth=1.0))
        ax.set_title(name, fontsize=9)
        axes.append(ax)
        extents.append(scene.extent(_TOP_MARGIN_M))
    lo = np.min([e[0] for e in extents], axis=0)
    hi = np.max([e[1] for e in extents], axis=0)
    for ax in axes:
        ax.set(xlim=(lo[0], hi[0]), ylim=(lo[1], hi[1]))
    fig.suptitle(title or 'filled: shown boxes; dashed: every object used; dots: the path by time',
                 fontsize=10)
    fig.tight_layout()
    with atomic_output(out) as tmp:
        fig.savefig(tmp, format='png', dpi=100)


def _scene_data(scene: _Scene) -> dict:
    """The JSON the HTML viewer draws; millimetres are plenty and keep the file small."""
    def boxes(rows: np.ndarray, labels: list[str]) -> list[dict]:
        return [{'label': label, 'color': to_hex(_color(label)), 'corners': np.round(c, 3).tolist()}
                for c, label in zip(box_corners(rows), labels, strict=True)]

    lo, hi = scene.extent(_VIEW3D_MARGIN_M)
    finite = np.isfinite(scene.pelvis).all(axis=1)
    path = np.c_[np.round(scene.pelvis, 3), np.round(scene.times_s / scene.duration_s, 4)].tolist()
    ml = boxes(*scene.ml)
    for box, row, score in zip(ml, scene.ml[0], scene.scores, strict=True):
        box['text'] = f'{box["label"]} {score:.2f}'
        box['top'] = np.round(row[:3] + [0.0, 0.0, row[5] / 2 + 0.05], 3).tolist()
    return {
        'center': np.round((lo + hi) / 2, 3).tolist(),
        'radius': round(float(np.linalg.norm(hi - lo)) / 2, 3),
        'floor': np.round(_floor_corners(lo, hi, scene.floor), 3).tolist(), 'edges': _BOX_EDGES.tolist(),
        'palette': [to_hex(c) for c in colormaps['viridis'](np.linspace(0.0, 1.0, 32))],
        'path': [point if ok else None for point, ok in zip(path, finite, strict=True)],
        'bones': np.round(_bone_segments(scene.joints[scene.stops]), 3).tolist(),
        'ml': ml, 'samples': [boxes(*sample) for sample in scene.samples], 'truth': boxes(*scene.truth),
    }


def render_prediction_html(traj: Trajectory, prediction: Prediction, out: str | Path,
                           truth: Boxes | None = None, *, title: str = '',
                           floor: float | None = None) -> None:
    """Write one self-contained HTML page with the scene of render_prediction as a 3D view to turn.

    A still picture hides boxes behind boxes; here a mouse drag rotates and the wheel zooms. The
    page loads nothing from anywhere (robots and CI are often offline): the scene is embedded as
    JSON and drawn by a small inline canvas script. title, truth and floor are as for
    render_prediction.
    """
    scene = _scene(traj, prediction, truth, floor)
    # '<' only occurs inside JSON strings, where \u003c means the same; escaping it means no label
    # can close the script element early.
    data = json.dumps(_scene_data(scene), separators=(',', ':')).replace('<', '\\u003c')
    page = _HTML.substitute(title=html.escape(title or _summary(traj, prediction)), scene=data)
    with atomic_output(out) as tmp:
        tmp.write_text(page, encoding='utf-8')


_HTML = Template('''<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>$title</title>
<style>
body { margin: 0; overflow: hidden; font: 13px sans-serif; }
#info { position: absolute; left: 8px; top: 6px; padding: 2px 6px; background: #ffffffd0; }
</style></head>
<body><div id="info">$title<br>drag: rotate, wheel: zoom. ML boxes solid and labelled, samples faint,
truth dashed, skeletons where the person stops; path coloured by time (purple: start, yellow: end)</div>
<canvas id="view"></canvas>
<script type="application/json" id="scene">$scene</script>
<script>
'use strict';
const scene = JSON.parse(document.getElementById('scene').textContent);
const canvas = document.getElementById('view');
const ctx = canvas.getContext('2d');
// Matplotlib's angles: the viewer looks from azimuth azim, elevation elev, towards the centre.
const view = {azim: -Math.PI / 3, elev: Math.PI / 6, zoom: 1};

// Orthographic projection of a world point (REP 103, z up) to canvas pixels.
function project(p) {
  const x = p[0] - scene.center[0], y = p[1] - scene.center[1], z = p[2] - scene.center[2];
  const ca = Math.cos(view.azim), sa = Math.sin(view.azim);
  const ce = Math.cos(view.elev), se = Math.sin(view.elev);
  const right = -sa * x + ca * y;
  const up = -ca * se * x - sa * se * y + ce * z;
  const scale = view.zoom * Math.min(canvas.width, canvas.height) / (2 * scene.radius);
  return [canvas.width / 2 + scale * right, canvas.height / 2 - scale * up];
}

function segment(a, b) {
  const p = project(a), q = project(b);
  ctx.moveTo(p[0], p[1]);
  ctx.lineTo(q[0], q[1]);
}

function stroke(color, width, alpha, dash) {
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.globalAlpha = alpha;
  ctx.setLineDash(dash);
  ctx.stroke();
}

function drawBox(box, width, alpha, dash) {
  ctx.beginPath();
  for (const [i, j] of scene.edges) segment(box.corners[i], box.corners[j]);
  stroke(box.color, width, alpha, dash);
}

function draw() {
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.beginPath();
  scene.floor.forEach(function (p, k) {
    const q = project(p);
    if (k === 0) ctx.moveTo(q[0], q[1]); else ctx.lineTo(q[0], q[1]);
  });
  ctx.globalAlpha = 1;
  ctx.fillStyle = '#e4e4e4';
  ctx.fill();
  for (const layout of scene.samples) for (const box of layout) drawBox(box, 1, 0.3, []);
  for (const box of scene.truth) drawBox(box, 1.5, 1, [6, 4]);
  const last = scene.palette.length - 1;
  for (let k = 1; k < scene.path.length; k++) {
    const a = scene.path[k - 1], b = scene.path[k];
    if (a === null || b === null) continue;
    ctx.beginPath();
    segment(a, b);
    stroke(scene.palette[Math.round(b[3] * last)], 2, 1, []);
  }
  ctx.beginPath();
  for (const [a, b] of scene.bones) segment(a, b);
  stroke('crimson', 1.5, 1, []);
  for (const box of scene.ml) drawBox(box, 2, 1, []);
  ctx.fillStyle = '#000000';
  ctx.font = '12px sans-serif';
  ctx.textAlign = 'center';
  for (const box of scene.ml) {
    const p = project(box.top);
    ctx.fillText(box.text, p[0], p[1] - 3);
  }
}

let drag = null;
canvas.addEventListener('mousedown', function (e) { drag = [e.clientX, e.clientY]; });
window.addEventListener('mouseup', function () { drag = null; });
window.addEventListener('mousemove', function (e) {
  if (drag === null) return;
  view.azim -= (e.clientX - drag[0]) * 0.01;
  view.elev = Math.max(-1.5, Math.min(1.5, view.elev + (e.clientY - drag[1]) * 0.01));
  drag = [e.clientX, e.clientY];
  draw();
});
canvas.addEventListener('wheel', function (e) {
  e.preventDefault();
  view.zoom *= Math.exp(-e.deltaY * 0.001);
  draw();
}, {passive: false});
function resize() {
  canvas.width = window.innerWidth;
  canvas.height = window.innerHeight;
  draw();
}
window.addEventListener('resize', resize);
resize();
</script></body></html>
''')
