import json
import re
import shutil
import struct
import subprocess

import matplotlib.image
import numpy as np
import pytest
from matplotlib.figure import Figure

from p2r_ros.core.classes import CLASS_COLORS, CLASS_INDEX
from p2r_ros.core.layout import Layout, Prediction
from p2r_ros.core.skeleton import JOINT_INDEX, NUM_JOINTS
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.viz import render_map, render_prediction, render_prediction_html, stop_frames

FPS = 30.0
PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
SCENE_JSON = re.compile(r'<script type="application/json" id="scene">(.*?)</script>', re.DOTALL)

# A standing skeleton relative to its pelvis: x forward, y left, z up. The toe joints sit 3 cm over
# the floor, which is what the predictor's floor estimate assumes, so a pelvis at 0.95 m puts the
# floor at exactly 0.
_OFFSETS = {
    'pelvis': (0, 0, 0), 'left_hip': (0, 0.1, -0.05), 'right_hip': (0, -0.1, -0.05),
    'spine1': (0, 0, 0.1), 'left_knee': (0.02, 0.1, -0.45), 'right_knee': (0.02, -0.1, -0.45),
    'spine2': (0, 0, 0.2), 'left_ankle': (0, 0.1, -0.85), 'right_ankle': (0, -0.1, -0.85),
    'spine3': (0, 0, 0.3), 'left_foot': (0.12, 0.1, -0.92), 'right_foot': (0.12, -0.1, -0.92),
    'neck': (0, 0, 0.5), 'left_collar': (0, 0.08, 0.45), 'right_collar': (0, -0.08, 0.45),
    'head': (0.02, 0, 0.65), 'left_shoulder': (0, 0.18, 0.45), 'right_shoulder': (0, -0.18, 0.45),
    'left_elbow': (0, 0.2, 0.2), 'right_elbow': (0, -0.2, 0.2), 'left_wrist': (0.05, 0.2, -0.05),
    'right_wrist': (0.05, -0.2, -0.05),
}
TEMPLATE = np.array([_OFFSETS[name] for name in sorted(_OFFSETS, key=JOINT_INDEX.get)])


def walk_stop_walk(lift=0.0):
    """2 s walking along +x at 1 m/s, 2 s standing at x = 2, 2 s walking on: 180 frames, one stop.

    The pelvis is still from frame 60 to frame 120, so stop_frames finds one stop in its middle,
    frame 90.
    """
    t = np.arange(180) / FPS
    x = np.clip(t, None, 2.0) + np.clip(t - 4.0, 0.0, None)
    pelvis = np.stack([x, np.zeros_like(x), np.full_like(x, 0.95 + lift)], axis=1)
    return pelvis[:, None, :] + TEMPLATE[None]


def layout(rows, labels, scores):
    return Layout.from_arrays(np.array(rows, dtype=float).reshape(-1, 7),
                              [CLASS_INDEX[name] for name in labels], scores)


CHAIR = [2.0, 0.8, 0.45, 0.5, 0.5, 0.9, 0.0]  # corners x 1.75/2.25, y 0.55/1.05, z 0/0.9
BED = [0.0, 2.0, 0.3, 2.0, 1.0, 0.6, np.pi / 2]  # long side along y: x -0.5/0.5, y 1/3, z 0/0.6
PREDICTION = Prediction(ml=layout([CHAIR, BED], ['chair', 'bed'], [0.9, 0.6]),
                        samples=(layout([CHAIR], ['chair'], [0.5]), layout([], [], [])))
TRUTH = (np.array([[2.0, 0.85, 0.4, 0.45, 0.45, 0.8, 0.1]]), ['chair'])


def png_size(path):
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE and data[12:16] == b'IHDR'
    return struct.unpack('>II', data[16:24])


def scene_of(path):
    page = path.read_text()
    match = SCENE_JSON.search(page)
    assert match is not None
    return page, json.loads(match.group(1))


def test_stop_frames_finds_the_one_stop_in_its_middle():
    pelvis = walk_stop_walk()[:, 0]
    assert stop_frames(pelvis, np.arange(len(pelvis)) / FPS) == [90]


def test_png_is_written_with_both_views(tmp_path):
    out = tmp_path / 'layout.png'
    render_prediction(Trajectory.from_array(walk_stop_walk(), fps=FPS), PREDICTION, out, truth=TRUTH)
    width, height = png_size(out)
    assert 1200 <= width <= 2400 and 500 <= height <= 1200 and width > 2 * height
    assert [p.name for p in tmp_path.iterdir()] == ['layout.png']


def count_near(image, rgb, tol=0.03):
    return int((np.abs(image[..., :3] - np.array(rgb)) < tol).all(axis=-1).sum())


def test_a_map_is_drawn_beside_the_last_window_on_the_same_axes(tmp_path):
    traj = Trajectory.from_array(walk_stop_walk(), fps=FPS)
    window = Trajectory(traj.joints[90:], traj.mask[90:], traj.timestamps_ns[90:])
    # The map holds a bed the last window no longer sees: its fill is on the left panel only.
    scene_map = layout([CHAIR, BED], ['chair', 'bed'], [0.97, 0.7])
    out = tmp_path / 'map.png'
    render_map(traj, scene_map, window, Prediction(ml=layout([CHAIR], ['chair'], [0.8])), out,
               truth=TRUTH, outline=np.array([[-1.0, -1.0], [7.0, -1.0], [7.0, 4.0], [-1.0, 4.0]]))
    width, height = png_size(out)
    assert 1500 <= width <= 1800 and 650 <= height <= 800
    image = matplotlib.image.imread(out)
    filled_bed = np.clip(0.55 * np.array(CLASS_COLORS['bed']) + 0.45, 0, 1)  # alpha 0.55 on white
    left, right = image[:, :width // 2], image[:, width // 2:]
    assert count_near(left, filled_bed, 0.04) > 300 and count_near(right, filled_bed, 0.04) < 20


def test_truth_boxes_are_drawn_in_their_class_colour_and_clutter_is_accepted(tmp_path):
    # Ground truth is the only thing drawn in the bed colour at full opacity: its dashed outline.
    ml = Prediction(ml=layout([CHAIR], ['chair'], [0.9]))
    traj = Trajectory.from_array(walk_stop_walk(), fps=FPS)
    truth = (np.array([BED, [-1.0, -1.0, 0.2, 0.4, 0.4, 0.4, 0.0]]), ['bed', 'rug'])
    render_prediction(traj, ml, tmp_path / 'without.png')
    render_prediction(traj, ml, tmp_path / 'with.png', truth=truth)
    bed = CLASS_COLORS['bed']
    without = count_near(matplotlib.image.imread(tmp_path / 'without.png'), bed)
    with_truth = count_near(matplotlib.image.imread(tmp_path / 'with.png'), bed)
    assert without < 20 and with_truth > 200


@pytest.mark.parametrize('case', ['empty', 'missing_joints', 'one_frame', 'no_stop'])
def test_degenerate_inputs_still_render(tmp_path, case):
    joints = walk_stop_walk()
    prediction = PREDICTION
    if case == 'empty':
        prediction = Prediction(ml=Layout())
    elif case == 'missing_joints':
        joints[10:21, 0] = np.nan  # the pelvis lost for 11 frames
        joints[:, JOINT_INDEX['left_wrist']] = np.nan
        joints[90, JOINT_INDEX['head']] = np.nan
    elif case == 'one_frame':
        joints = joints[:1]
    else:
        joints = joints[:60]  # walking only
    traj = Trajectory.from_array(joints, fps=FPS)
    render_prediction(traj, prediction, tmp_path / 'out.png')
    render_prediction_html(traj, prediction, tmp_path / 'out.html')
    assert png_size(tmp_path / 'out.png')[0] > 1000
    _, scene = scene_of(tmp_path / 'out.html')
    assert len(scene['path']) == len(joints)
    # The stop is still found on the frames that have a pelvis; its skeleton loses the two bones
    # ending at missing joints, and the path has a gap where the pelvis is missing.
    bones = {'empty': NUM_JOINTS - 1, 'missing_joints': NUM_JOINTS - 3, 'one_frame': 0, 'no_stop': 0}
    assert len(scene['bones']) == bones[case]
    gap = list(range(10, 21)) if case == 'missing_joints' else []
    assert [k for k, point in enumerate(scene['path']) if point is None] == gap


def test_html_embeds_the_scene_with_hand_checked_geometry(tmp_path):
    out = tmp_path / 'layout.html'
    render_prediction_html(Trajectory.from_array(walk_stop_walk(), fps=FPS), PREDICTION, out, truth=TRUTH)
    page, scene = scene_of(out)
    assert 'chair 0.90' in page and 'bed 0.60' in page
    assert '://' not in page and 'src=' not in page  # nothing to fetch: the page works offline
    assert [box['label'] for box in scene['ml']] == ['chair', 'bed']
    assert [len(sample) for sample in scene['samples']] == [1, 0] and len(scene['truth']) == 1
    chair, bed = (np.array(box['corners']) for box in scene['ml'])
    for corners, expected in ((chair, [(1.75, 2.25), (0.55, 1.05), (0.0, 0.9)]),
                              (bed, [(-0.5, 0.5), (1.0, 3.0), (0.0, 0.6)])):
        for axis, values in enumerate(expected):
            np.testing.assert_allclose(sorted(set(corners[:, axis])), values, atol=1e-9)
    assert scene['ml'][0]['top'] == [2.0, 0.8, 0.95]
    assert scene['ml'][0]['color'] == '#2ca02c'  # tab20's green: CLASS_COLORS['chair']
    # Feet 3 cm over z = 0 put the floor at 0; the one stop is frame 90, standing at x = 2.
    assert {p[2] for p in scene['floor']} == {0.0}
    assert len(scene['bones']) == NUM_JOINTS - 1 and scene['bones'][0][0] == [2.0, 0.0, 0.95]
    assert scene['path'][0] == [0.0, 0.0, 0.95, 0.0] and scene['path'][-1][3] == 1.0
    assert sorted({tuple(sorted(edge)) for edge in scene['edges']}) == sorted(
        {(0, 1), (1, 2), (2, 3), (0, 3), (4, 5), (5, 6), (6, 7), (4, 7), (0, 4), (1, 5), (2, 6), (3, 7)})


def test_the_floor_follows_the_window_or_the_caller(tmp_path):
    out = tmp_path / 'layout.html'
    lifted = Trajectory.from_array(walk_stop_walk(lift=1.2), fps=FPS)  # a person upstairs
    render_prediction_html(lifted, PREDICTION, out)
    assert {p[2] for p in scene_of(out)[1]['floor']} == {1.2}
    render_prediction_html(lifted, PREDICTION, out, floor=1.0)
    assert {p[2] for p in scene_of(out)[1]['floor']} == {1.0}


def test_view_holds_ml_and_truth_boxes_but_not_stray_samples(tmp_path):
    far = [10.0, 0.0, 0.45, 0.5, 0.5, 0.9, 0.0]  # x up to 10.25; the view adds 0.3 m
    stray = [-20.0, 0.0, 0.45, 0.5, 0.5, 0.9, 0.0]
    prediction = Prediction(ml=layout([far], ['chair'], [0.9]), samples=(layout([stray], ['chair'], [0.9]),))
    out = tmp_path / 'layout.html'
    render_prediction_html(Trajectory.from_array(walk_stop_walk(), fps=FPS), prediction, out)
    xs = [p[0] for p in scene_of(out)[1]['floor']]
    # The path runs from x = 0 to 4 with 0.5 m around it in the 3D view.
    assert min(xs) == pytest.approx(-0.5) and max(xs) == pytest.approx(10.55)


def test_labels_cannot_break_out_of_the_page(tmp_path):
    label = '</script><script>alert(1)</script>'
    out = tmp_path / 'layout.html'
    render_prediction_html(Trajectory.from_array(walk_stop_walk(), fps=FPS), PREDICTION, out,
                           truth=(TRUTH[0], [label]), title='<b>&</b>')
    page, scene = scene_of(out)
    assert page.count('</script>') == 2 and scene['truth'][0]['label'] == label
    assert '<title>&lt;b&gt;&amp;&lt;/b&gt;</title>' in page


@pytest.mark.parametrize('truth, message', [
    ((np.zeros((1, 6)), ['chair']), r'truth boxes must have shape \(N, 7\)'),
    ((np.zeros((2, 7)), ['chair']), '2 boxes but 1 labels'),
    ((np.zeros((1, 7)), 'chair'), 'truth labels'),
    ((np.full((1, 7), np.nan), ['chair']), 'NaN'),
    (object(), r'\(boxes, labels\) pair, got object'),
])
def test_bad_truth_raises_before_any_file(tmp_path, truth, message):
    traj = Trajectory.from_array(walk_stop_walk(), fps=FPS)
    for render, name in ((render_prediction, 'out.png'), (render_prediction_html, 'out.html')):
        with pytest.raises(ValueError, match=message):
            render(traj, PREDICTION, tmp_path / name, truth=truth)
    assert list(tmp_path.iterdir()) == []


def test_other_bad_inputs_are_named(tmp_path):
    traj = Trajectory.from_array(walk_stop_walk(), fps=FPS)
    lost = walk_stop_walk()
    lost[:, 0] = np.nan
    cases = [((traj.joints, PREDICTION), 'must be a Trajectory'),
             ((traj, PREDICTION.ml), 'must be a Prediction'),
             ((Trajectory.from_array(lost, fps=FPS), PREDICTION), 'pelvis is missing in every frame')]
    for args, message in cases:
        with pytest.raises(ValueError, match=message):
            render_prediction(*args, tmp_path / 'out.png')
    with pytest.raises(ValueError, match='floor must be a finite height'):
        render_prediction_html(traj, PREDICTION, tmp_path / 'out.html', floor=float('nan'))
    with pytest.raises(ValueError, match='does not exist'):
        render_prediction(traj, PREDICTION, tmp_path / 'missing' / 'out.png')
    assert list(tmp_path.iterdir()) == []


def test_a_failing_save_leaves_nothing_behind(tmp_path, monkeypatch):
    def half_written(self, path, **kwargs):
        path.write_bytes(PNG_SIGNATURE)
        raise OSError('disk full')

    monkeypatch.setattr(Figure, 'savefig', half_written)
    with pytest.raises(OSError, match='disk full'):
        render_prediction(Trajectory.from_array(walk_stop_walk(), fps=FPS), PREDICTION, tmp_path / 'out.png')
    assert list(tmp_path.iterdir()) == []


# Runs the page's script in node with a recording stand-in for the canvas, the DOM and the window.
_NODE_DRIVER = r'''
const fs = require('fs'), vm = require('vm');
const page = fs.readFileSync(process.argv[2], 'utf8');
const data = page.match(/<script type="application\/json" id="scene">([\s\S]*?)<\/script>/)[1];
const code = page.match(/<script>([\s\S]*?)<\/script>/)[1];
let calls = [];
const ctx = new Proxy({}, {
  get: (t, name) => (name in t ? t[name] : (...args) => calls.push([name, ...args])),
  set: (t, name, value) => { t[name] = value; return true; },
});
const on = {};
const canvas = {width: 0, height: 0, getContext: () => ctx,
                addEventListener: (name, f) => { on['canvas.' + name] = f; }};
const window = {innerWidth: 800, innerHeight: 600,
                addEventListener: (name, f) => { on['window.' + name] = f; }};
const document = {getElementById: (id) => (id === 'scene' ? {textContent: data} : canvas)};
const box = {window, document, Math, JSON};
vm.createContext(box);
vm.runInContext(code, box);
const c = JSON.parse(data).center;
const report = {
  lines: calls.filter((k) => k[0] === 'lineTo').length,
  texts: calls.filter((k) => k[0] === 'fillText').map((k) => k[1]),
  finite: calls.every((k) => k.slice(1).every((v) => typeof v !== 'number' || Number.isFinite(v))),
  centre: box.project(c), above: box.project([c[0], c[1], c[2] + 1]),
};
calls = [];
on['canvas.mousedown']({clientX: 100, clientY: 100});
on['window.mousemove']({clientX: 160, clientY: 100});
report.redrawn = calls.length > 0;
report.turned = box.project([c[0], c[1], c[2] + 1]);
on['canvas.wheel']({deltaY: -100, preventDefault: () => {}});
report.zoomed = box.project([c[0], c[1], c[2] + 1]);
console.log(JSON.stringify(report));
'''


@pytest.mark.skipif(shutil.which('node') is None, reason='needs node to run the page script')
def test_page_script_draws_the_scene_and_turns(tmp_path):
    out = tmp_path / 'layout.html'
    render_prediction_html(Trajectory.from_array(walk_stop_walk(), fps=FPS), PREDICTION, out, truth=TRUTH)
    scene = scene_of(out)[1]
    driver = tmp_path / 'driver.js'
    driver.write_text(_NODE_DRIVER)
    report = json.loads(subprocess.run(['node', str(driver), str(out)], check=True, capture_output=True,
                                       text=True, timeout=30).stdout)
    # 3 floor sides, 12 edges for each of 2 ML, 1 sampled and 1 true box, 179 path steps, 21 bones.
    assert report['lines'] == 3 + 12 * 4 + 179 + 21
    assert report['texts'] == ['chair 0.90', 'bed 0.60'] and report['finite']
    # Orthographic at elevation 30 degrees: the centre lands mid-canvas, a vertical metre above it
    # lands straight above, shortened by cos(30 degrees); turning about z keeps it there.
    scale = 600 / (2 * scene['radius'])
    assert report['centre'] == pytest.approx([400, 300])
    assert report['above'] == pytest.approx([400, 300 - scale * np.cos(np.pi / 6)])
    assert report['redrawn'] and report['turned'] == pytest.approx(report['above'])
    # The wheel zooms about the centre by exp(0.1) per 100 units.
    assert 300 - report['zoomed'][1] == pytest.approx((300 - report['above'][1]) * np.exp(0.1))
