import copy
import json
from dataclasses import asdict, replace

import numpy as np
import pytest
import torch

from p2r_ros.core.classes import CLASS_INDEX, NUM_CLASSES
from p2r_ros.core.skeleton import JOINT_INDEX
from p2r_ros.core.trajectory import Trajectory
from p2r_ros.inference.checkpoint import checkpoint_paths, load_checkpoint, save_checkpoint, upgrade_meta
from p2r_ros.inference.predictor import DEFAULT_WEIGHTS, Predictor
from p2r_ros.model import DecodeConfig
from p2r_ros.model.seats import CHAIR_SIZE


@pytest.fixture(scope='module')
def predictor():
    return Predictor.untrained('small', seed=3)


@pytest.fixture(scope='module')
def demo(demo_joints_path):
    return Trajectory.from_array(np.load(demo_joints_path), fps=5.0, layout='unity53',
                                 convention='unity')


def shifted(traj, offset):
    return Trajectory(joints=traj.joints + np.asarray(offset, dtype=np.float32), mask=traj.mask,
                      timestamps_ns=traj.timestamps_ns, frame_id=traj.frame_id)


def test_boxes_follow_the_trajectory_wherever_it_is(predictor, demo):
    # Untrained, every box lies on the person's path, where the free-path test (in the model
    # frame, like the rest of decoding) would drop them all: it is off here.
    decoding = Predictor(predictor.model, replace(predictor.decode_config, free_path=False))
    base = decoding.predict(demo, threshold=0.0)
    assert len(base) > 0
    moved = decoding.predict(shifted(demo, [12.0, -30.0, 2.5]), threshold=0.0)
    a, la, sa = base.arrays()
    b, lb, sb = moved.arrays()
    np.testing.assert_allclose(b[:, :3] - a[:, :3], np.tile([12.0, -30.0, 2.5], (len(a), 1)),
                               atol=1e-3)
    np.testing.assert_allclose(b[:, 3:], a[:, 3:], atol=1e-4)
    assert la.tolist() == lb.tolist()
    np.testing.assert_allclose(sa, sb, atol=1e-5)


def test_layout_carries_frame_and_newest_stamp(predictor, demo):
    layout = predictor.predict(demo, threshold=0.0)
    assert layout.frame_id == 'world' and layout.stamp_ns == demo.timestamps_ns[-1]
    scores = [b.score for b in layout.boxes]
    assert scores == sorted(scores, reverse=True)


def boxes_of(layouts):
    return [layout.arrays()[0].tolist() for layout in layouts]


def test_samples_reproducible_per_seed_and_different_across_seeds(predictor, demo):
    one = predictor.sample(demo, n=3, seed=5, threshold=0.0)
    again = predictor.sample(demo, n=3, seed=5, threshold=0.0)
    other = predictor.sample(demo, n=3, seed=6, threshold=0.0)
    assert len(one) == 3
    assert boxes_of(one) == boxes_of(again)
    assert boxes_of(one) != boxes_of(other)


def test_samples_share_one_encoder_pass(predictor, demo, monkeypatch):
    calls = []
    original = predictor.network.encode
    monkeypatch.setattr(predictor.network, 'encode', lambda *a, **k: calls.append(1) or original(*a, **k))
    prediction = predictor.predict_with_samples(demo, n=10, seed=0)
    assert len(prediction.samples) == 10 and len(calls) == 1


def test_a_batch_of_windows_predicts_what_each_window_does_alone(predictor, demo):
    """Each window draws its samples from its own generator, so the batch's samples are each
    window's own too; the batched matrix products may round differently.
    """
    windows = [demo, shifted(demo, [3.0, -2.0, 0.5]),
               Trajectory(joints=demo.joints[40:], mask=demo.mask[40:],
                          timestamps_ns=demo.timestamps_ns[40:], frame_id='other')]
    floors = [None, 0.4, None]
    many = predictor.predict_many(windows, floors, samples=4, seed=3, threshold=0.0)
    assert len(many) == 3
    for window, floor, batched in zip(windows, floors, many, strict=True):
        alone = predictor.predict_with_samples(window, 4, seed=3, floor=floor, threshold=0.0)
        assert len(batched.samples) == 4 and batched.ml.frame_id == window.frame_id
        for a, b in zip((alone.ml, *alone.samples), (batched.ml, *batched.samples), strict=True):
            (ba, la, sa), (bb, lb, sb) = a.arrays(), b.arrays()
            assert la.tolist() == lb.tolist() and a.stamp_ns == b.stamp_ns
            np.testing.assert_allclose(bb, ba, atol=1e-5)
            np.testing.assert_allclose(sb, sa, atol=1e-6)
    assert [p.samples for p in predictor.predict_many(windows)] == [(), (), ()]
    assert predictor.predict_many([]) == []
    with pytest.raises(ValueError, match='floors'):
        predictor.predict_many(windows, [0.0])
    with pytest.raises(ValueError, match='samples'):
        predictor.predict_many(windows, samples=-1)


def test_missing_joints_still_predict(predictor, demo):
    joints = demo.joints.copy()
    joints[:, 20:22] = np.nan  # no wrists at all, as from a tracker that loses the hands
    joints[::7, 0] = np.nan  # and a pelvis that drops out now and then
    traj = Trajectory.from_array(joints, fps=5.0)
    layout = predictor.predict(traj, threshold=0.0)
    assert all(np.isfinite(b.as_array()).all() for b in layout.boxes)


@pytest.mark.parametrize('joints, message', [
    (np.full((10, 22, 3), np.nan), 'pelvis is missing'),
    (np.zeros((1, 22, 3)), 'at least 2 frames'),
])
def test_bad_windows_raise_clear_errors(predictor, joints, message):
    with pytest.raises(ValueError, match=message):
        predictor.predict(Trajectory.from_array(joints, fps=30.0))


def test_not_a_trajectory_is_refused(predictor):
    with pytest.raises(ValueError, match='expected a Trajectory'):
        predictor.predict(np.zeros((10, 22, 3)))


def test_a_loaded_checkpoint_predicts_exactly_like_its_model(predictor, demo, tmp_path):
    meta = {'model': predictor.meta['model'], 'decode': predictor.decode_config.__dict__.copy()}
    save_checkpoint(tmp_path / 'ckpt', predictor.model.state_dict(), meta)
    loaded = Predictor.load(tmp_path / 'ckpt.json')
    for a, b in zip(predictor.predict_with_samples(demo, 4, seed=2, threshold=0.0).samples,
                    loaded.predict_with_samples(demo, 4, seed=2, threshold=0.0).samples,
                    strict=True):
        assert a == b
    assert predictor.predict(demo, threshold=0.0) == loaded.predict(demo, threshold=0.0)


def test_a_checkpoint_older_than_a_decode_setting_takes_it_from_its_preset(predictor, tmp_path):
    decode = {k: v for k, v in predictor.decode_config.__dict__.items() if k != 'floor_gap'}
    decode['nms_iou'] = 0.2  # the checkpoint's own settings still win
    meta = {'model': predictor.meta['model'], 'decode': decode}
    save_checkpoint(tmp_path / 'preset', predictor.model.state_dict(), {**meta, 'preset': 'small'})
    loaded = Predictor.load(tmp_path / 'preset')
    assert loaded.decode_config.floor_gap == DecodeConfig.from_preset('small').floor_gap
    assert loaded.decode_config.nms_iou == 0.2
    save_checkpoint(tmp_path / 'bare', predictor.model.state_dict(), meta)
    with pytest.raises(ValueError, match=r"lacks keys \['floor_gap'\]"):
        Predictor.load(tmp_path / 'bare')


def test_a_checkpoint_older_than_the_scene_context_loads_without_it(predictor, demo, tmp_path):
    model = {k: v for k, v in predictor.meta['model'].items() if k != 'scene_context'}
    weights = {k: v for k, v in predictor.model.state_dict().items() if not k.startswith('scene.')}
    meta = {'model': model, 'decode': predictor.decode_config.__dict__.copy()}
    save_checkpoint(tmp_path / 'old', weights, meta)
    old = Predictor.load(tmp_path / 'old')
    assert not old.model.config.scene_context and old.model.scene is None
    # The untrained predictor's scene context starts at zero: the same layout either way.
    assert old.predict(demo, threshold=0.0) == predictor.predict(demo, threshold=0.0)


def test_a_checkpoint_older_than_the_interaction_head_loads_without_it_or_its_gate(
        predictor, demo, tmp_path):
    model = {k: v for k, v in predictor.meta['model'].items() if k != 'interaction_head'}
    weights = {k: v for k, v in predictor.model.state_dict().items()
               if not k.startswith('interaction.')}
    # Seats completed from posture follow the head too (seats.rest_seats): left out here.
    decode = {k: v for k, v in asdict(predictor.decode_config).items() if k != 'interaction_gate'}
    decode['seat_completion'] = False
    save_checkpoint(tmp_path / 'old', weights, {'model': model, 'decode': decode, 'preset': 'small'})
    old = Predictor.load(tmp_path / 'old')
    assert not old.model.config.interaction_head and old.model.interaction is None
    assert not old.decode_config.interaction_gate
    # The same network without its gate: the same layout.
    ungated = {**asdict(predictor.decode_config), 'interaction_gate': False, 'seat_completion': False}
    save_checkpoint(tmp_path / 'ungated', predictor.model.state_dict(),
                    {'model': predictor.meta['model'], 'decode': ungated})
    assert old.predict(demo, threshold=0.0) == Predictor.load(tmp_path / 'ungated').predict(
        demo, threshold=0.0)


def test_upgrading_completes_an_old_checkpoints_json_and_keeps_a_current_one(predictor):
    current = {'preset': 'small', 'model': predictor.meta['model'], 'decode': asdict(predictor.decode_config)}
    assert upgrade_meta(current) == current
    old = {'preset': 'small',
           'model': {k: v for k, v in current['model'].items() if k != 'scene_context'},
           'decode': {k: v for k, v in current['decode'].items() if k != 'floor_gap'}}
    as_read = copy.deepcopy(old)
    upgraded = upgrade_meta(old)
    assert old == as_read  # a copy: what was read stays as it was
    assert upgraded['model']['scene_context'] is False
    assert upgraded['decode']['floor_gap'] == DecodeConfig.from_preset('small').floor_gap
    assert upgrade_meta(upgraded) == upgraded


def test_the_shipped_checkpoint_needs_no_upgrade():
    _, meta = load_checkpoint(DEFAULT_WEIGHTS)
    assert meta == json.loads(checkpoint_paths(DEFAULT_WEIGHTS)[1].read_text())


def test_a_checkpoint_carries_its_class_sizes_into_decoding(predictor, demo, tmp_path):
    meta = {'model': predictor.meta['model'], 'decode': predictor.decode_config.__dict__.copy(),
            'data': {'class_sizes': {'chair': [[0.5, 0.5, 0.9]]}}}
    save_checkpoint(tmp_path / 'sized', predictor.model.state_dict(), meta)
    sized = Predictor.load(tmp_path / 'sized')
    assert sized.class_sizes.shape == (NUM_CLASSES, 1, 3)
    np.testing.assert_array_equal(sized.class_sizes[CLASS_INDEX['chair']], [[0.5, 0.5, 0.9]])
    plain = predictor.predict(demo, threshold=0.0)
    fitted = sized.predict(demo, threshold=0.0)
    weight = predictor.decode_config.size_prior
    for a, b in zip(plain.boxes, fitted.boxes, strict=True):
        assert a.label == b.label
        if a.label == 'chair':
            expected = np.exp((1 - weight) * np.log(a.size) + weight * np.log([0.5, 0.5, 0.9]))
            np.testing.assert_allclose(b.size, expected, rtol=1e-6)
        else:
            np.testing.assert_allclose(b.size, a.size)


def test_a_mismatched_checkpoint_pair_is_refused(predictor, tmp_path):
    meta = {'model': predictor.meta['model'], 'decode': predictor.decode_config.__dict__.copy()}
    save_checkpoint(tmp_path / 'a', predictor.model.state_dict(), meta)
    save_checkpoint(tmp_path / 'b', {'x': torch.zeros(3)}, meta)
    (tmp_path / 'b.safetensors').replace(tmp_path / 'a.safetensors')
    with pytest.raises(ValueError, match='does not belong'):
        load_checkpoint(tmp_path / 'a')
    with pytest.raises(ValueError, match='not found'):
        Predictor.load(tmp_path / 'missing')


def test_shipped_weights_load_and_find_furniture_along_the_demo(demo):
    shipped = Predictor.load()
    assert shipped.meta['preset'] == 'small' and shipped.meta['data']['split'] == 's1'
    # Its training data's typical sizes, three per class and every class seen, fit its boxes.
    assert shipped.class_sizes.shape == (NUM_CLASSES, shipped.decode_config.size_templates, 3)
    assert (shipped.class_sizes > 0.01).all() and (shipped.class_sizes < 4.0).all()
    prediction = shipped.predict_with_samples(demo, n=3, seed=0)
    boxes, labels, scores = prediction.ml.arrays()
    assert len(boxes) >= 1 and ((scores > 0) & (scores <= 1)).all()
    # Every published box is a plausible piece of furniture near where the person went.
    assert ((boxes[:, 3:6] > 0.05) & (boxes[:, 3:6] < 4.0)).all()
    pelvis = demo.joints[:, 0]
    nearest = np.linalg.norm(boxes[:, None, :2] - pelvis[None, :, :2], axis=-1).min(axis=1)
    assert (nearest < 2.0).all()
    assert len(prediction.samples) == 3


def _seated_window(seconds: float = 12.0, fps: float = 10.0) -> Trajectory:
    """A body sitting still at (1, 2) facing +x: thighs flat at 0.5 m, trunk upright, shins down."""
    pelvis = np.array([1.0, 2.0, 0.5])
    body = np.repeat(pelvis[None], 22, axis=0)
    for side, y in (('left', 0.1), ('right', -0.1)):
        body[JOINT_INDEX[f'{side}_hip']] = pelvis + [0.0, y, 0.0]
        body[JOINT_INDEX[f'{side}_knee']] = pelvis + [0.45, y, 0.0]
        body[JOINT_INDEX[f'{side}_ankle']] = pelvis + [0.45, y, -0.42]
        body[JOINT_INDEX[f'{side}_foot']] = pelvis + [0.55, y, -0.47]
    for name, up in (('spine1', 0.1), ('spine2', 0.2), ('spine3', 0.3), ('neck', 0.5), ('head', 0.65)):
        body[JOINT_INDEX[name]] = pelvis + [0.0, 0.0, up]
    frames = np.repeat(body[None], int(seconds * fps), axis=0)
    frames += np.random.default_rng(0).normal(0.0, 0.002, frames.shape)  # a tracker's jitter
    return Trajectory.from_array(frames, fps=fps)


def test_a_body_sitting_in_an_interaction_gets_a_seat_in_every_published_layout():
    predictor = Predictor.untrained('small', seed=3)
    # The head made sure of an interaction everywhere: its last layer's bias alone, at +10.
    head = predictor.network.interaction[-1]
    with torch.no_grad():
        head.weight.zero_()
        head.bias.fill_(10.0)
    window = _seated_window()

    def seats_under_the_pelvis(layout):
        return [b for b in layout.boxes if b.label == 'chair' and np.allclose(b.size, CHAIR_SIZE)
                and np.allclose(b.center[:2], [1.0, 2.0], atol=0.01)]

    prediction = predictor.predict_with_samples(window, n=3)
    for layout in (prediction.ml, *prediction.samples):
        [seat] = seats_under_the_pelvis(layout)
        assert seat.center[2] == pytest.approx(CHAIR_SIZE[2] / 2, abs=0.02)  # on the feet's floor
        assert seat.yaw == pytest.approx(0.0, abs=0.05)  # facing where the hips face, +x
        assert seat.score == pytest.approx(0.5 * torch.sigmoid(torch.tensor(10.0)).item(), rel=1e-6)
    off = Predictor(predictor.model, replace(predictor.decode_config, seat_completion=False), predictor.meta)
    assert not seats_under_the_pelvis(off.predict(window))
