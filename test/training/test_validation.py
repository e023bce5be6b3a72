import json
import shutil
from dataclasses import fields

import numpy as np
import pytest

from p2r_ros.inference.predictor import DEFAULT_WEIGHTS
from p2r_ros.inference.preprocess import model_input
from p2r_ros.training.augment import AugmentConfig
from p2r_ros.training.data import Sample, open_dataset
from p2r_ros.training.evaluation import evaluation_examples
from p2r_ros.training.report import evaluate_checkpoint
from p2r_ros.training.validation import (
    INPUT_DIFFERENCES,
    load_part,
    load_predictor,
    map_cells,
    parse_part,
    part_parser,
    score_ml,
    tracker_example,
)


def standing_sample(frames: int = 50) -> Sample:
    """A person swaying in front of a chair for 10 s at 5 fps."""
    rng = np.random.default_rng(1)
    joints = rng.normal(0.0, 0.1, (frames, 22, 3)) + np.array([1.0, 2.0, 0.9])
    joints[:, :, 0] += 0.2 * np.sin(np.arange(frames) / 4)[:, None]
    boxes = np.array([[1.5, 2.0, 0.45, 0.5, 0.5, 0.9, 0.3]])
    return Sample(sequence_id=7, room_id='room_00000', room_kind='bedroom', fps=5.0,
                  joints=joints.astype(np.float32), action=np.zeros(frames, np.int8),
                  active_item=np.zeros(frames, np.int16), room_outline=np.zeros((4, 2)),
                  furniture_boxes=boxes, furniture_labels=['chair'], target_items=np.array([0]),
                  target_interactions=['sit'], body_height=1.7)



@pytest.fixture
def unsized_checkpoint(tmp_path):
    """The shipped weights with the class sizes taken out of their JSON, as older runs wrote them."""
    for suffix in ('.json', '.safetensors'):
        shutil.copy(DEFAULT_WEIGHTS.with_suffix(suffix), tmp_path / f'old{suffix}')
    meta = json.loads((tmp_path / 'old.json').read_text())
    del meta['data']['class_sizes']
    (tmp_path / 'old.json').write_text(json.dumps(meta))
    return tmp_path / 'old'


def test_every_input_difference_changes_one_setting_of_the_clean_view():
    clean = AugmentConfig.none()
    assert INPUT_DIFFERENCES[0] == ('as generated', clean)
    for name, config in INPUT_DIFFERENCES[1:]:
        changed = [f.name for f in fields(clean) if getattr(config, f.name) != getattr(clean, f.name)]
        assert len(changed) == 1, (name, changed)
    assert len({name for name, _ in INPUT_DIFFERENCES}) == len(INPUT_DIFFERENCES)


def test_load_part_takes_every_nth_sequence_of_the_split(tiny_data):
    ids = [s.sequence_id for s in open_dataset(tiny_data, 's1/train')]
    assert [s.sequence_id for s in load_part(str(tiny_data), 's1/train', 3)] == ids[::3]
    assert [s.sequence_id for s in load_part(str(tiny_data), 's1/train')] == ids
    with pytest.raises(ValueError, match='every must be >= 1'):
        load_part(str(tiny_data), 's1/train', 0)


def test_a_checkpoint_without_class_sizes_is_refused(unsized_checkpoint, tiny_data, monkeypatch, capsys):
    assert load_predictor(None).class_sizes is not None
    with pytest.raises(ValueError, match='records no data.class_sizes'):
        load_predictor(str(unsized_checkpoint))
    monkeypatch.setattr('sys.argv', ['tool', '--data', str(tiny_data), '--checkpoint',
                                     str(unsized_checkpoint)])
    with pytest.raises(SystemExit) as exit_info:
        parse_part(part_parser('a tool'))
    assert exit_info.value.code == 2
    message = f'checkpoint {unsized_checkpoint} records no data.class_sizes: upgrade it before scoring it'
    assert capsys.readouterr().err.splitlines()[-1] == f'tool: error: {message}'


def test_parse_part_loads_the_sequences_it_names(tiny_data, monkeypatch):
    monkeypatch.setattr('sys.argv', ['tool', '--data', str(tiny_data), '--split', 's1/test', '--every', '2'])
    args, predictor, samples = parse_part(part_parser('a tool'))
    assert args.checkpoint is None and predictor.class_sizes is not None
    ids = [s.sequence_id for s in open_dataset(tiny_data, 's1/test')]
    assert [s.sequence_id for s in samples] == ids[::2]


def interior_error(example: dict, clean: dict, sample: Sample) -> np.ndarray:
    """The joints' difference from the clean example's in the room's frame (the noise moves the
    window's offset too, through the floor estimate), without the first and last model frames,
    whose averaging windows shrink to one source frame.
    """
    offset, clean_offset = (sample.target_boxes[0, :3] - e['boxes'][0, :3] for e in (example, clean))
    return ((example['joints'] + offset) - (clean['joints'] + clean_offset))[1:-1]


def test_a_noise_row_adds_seeded_noise_that_resampling_averages(tiny_data):
    samples = load_part(str(tiny_data), 's1/test')
    noisy = dict(INPUT_DIFFERENCES)['joint noise 5 cm']
    first, again = evaluation_examples(samples, 64, noisy), evaluation_examples(samples, 64, noisy)
    np.testing.assert_array_equal(first[0]['joints'], again[0]['joints'])
    clean = evaluation_examples(samples, 64)
    # Each interior model frame is the mean of the stored frames within half a model period.
    per_model_frame = (len(samples[0].joints) - 1) / 63
    error = interior_error(first[0], clean[0], samples[0])
    assert np.std(error) == pytest.approx(0.05 / np.sqrt(per_model_frame), rel=0.05)


def test_the_clean_row_is_the_map_p2r_evaluate_reports(tiny_data):
    predictor = load_predictor(None)
    samples = load_part(str(tiny_data), 's1/test')
    mine = score_ml(predictor, evaluation_examples(samples, predictor.num_frames, INPUT_DIFFERENCES[0][1]))
    theirs = evaluate_checkpoint(None, tiny_data, 's1', hypotheses=0, progress=False)
    assert mine['map@0.25'] == theirs['map@0.25'] and mine['map@0.5'] == theirs['map@0.5']
    assert 0.0 < mine['map@0.25'] <= 1.0
    low, high = theirs['map@0.25_interval']  # the bootstrap interval over the test sequences
    assert low <= theirs['map@0.25'] <= high and low < high
    assert f'{100 * low:.1f}-{100 * high:.1f}' in theirs['markdown']


def test_tracker_noise_is_averaged_down_by_the_source_frames_per_model_frame(tiny_data):
    sample = load_part(str(tiny_data), 's1/test')[0]
    rate, noise, frames = 30.0, 0.05, 64
    clean = tracker_example(sample, rate, 0.0, frames)
    noisy = tracker_example(sample, rate, noise, frames)
    np.testing.assert_array_equal(noisy['joints'], tracker_example(sample, rate, noise, frames)['joints'])
    # The ground truth is the targets, moved by the window's offset like the joints.
    assert noisy['box_mask'].sum() == len(sample.target_items)
    np.testing.assert_allclose(noisy['boxes'][noisy['box_mask'], 3:], sample.target_boxes[:, 3:], atol=1e-6)
    # Each interior model frame averages the independent noise of duration x rate / 63 source frames.
    per_model_frame = (len(sample.joints) - 1) / sample.fps * rate / (frames - 1)
    error = interior_error(noisy, clean, sample)
    assert np.std(error) == pytest.approx(noise / np.sqrt(per_model_frame), rel=0.05)


def test_a_noise_free_tracker_at_the_stored_rate_gives_the_stored_frames():
    # Stamps and positions agree: played back at its own 5 fps, a sequence is its stored frames.
    sample = standing_sample()
    played = tracker_example(sample, sample.fps, 0.0, 32)
    joints = sample.joints.astype(np.float64)
    stored, mask, offset = model_input(joints, np.ones(joints.shape[:2], dtype=bool),
                                       np.arange(len(joints)) / sample.fps, 32)
    np.testing.assert_allclose(played['joints'], stored, atol=1e-6)
    np.testing.assert_allclose(played['boxes'][:1, :3], sample.target_boxes[:, :3] - offset, atol=1e-6)
    assert played['box_mask'].sum() == 1


def test_map_cells_are_percent_to_one_decimal():
    assert map_cells({'map@0.25': 0.5871, 'map@0.5': 0.3449}) == '| 58.7 | 34.5 |'
