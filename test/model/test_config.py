"""Presets: the paper's sizes, and every way a config can be wrong."""

import dataclasses

import pytest

from p2r_ros.model import DecodeConfig, LossConfig, P2RNet, P2RNetConfig, TrainConfig


def test_presets_load_with_paper_sizes():
    paper = P2RNetConfig.from_preset('paper')
    assert (paper.num_frames, paper.num_seeds, paper.num_proposals, paper.gcn_blocks,
            paper.gcn_channels, paper.pose_channels, paper.frame_channels,
            paper.temporal_neighbours, paper.num_modes, paper.max_hop) == \
        (768, 512, 128, 6, 64, 64, 256, 20, 100, 5)
    assert paper.num_partitions == 11
    train = TrainConfig.from_preset('paper')
    assert (train.batch_size, train.lr, train.epochs, train.milestones) == \
        (8, 1e-3, 180, (80, 120, 160))
    loss = LossConfig.from_preset('small')
    assert [loss.weight(t) for t in ('vote', 'objectness', 'center', 'size', 'heading',
                                     'class')] == [10, 5, 10, 10, 10, 1]
    decode = DecodeConfig.from_preset('small')
    assert (decode.nms_iou, decode.eval_threshold, decode.publish_threshold) == (0.1, 0.05, 0.5)
    assert isinstance(TrainConfig.from_preset('small').milestones, tuple)


def test_bad_configs_raise():
    with pytest.raises(ValueError, match='nope'):
        P2RNetConfig.from_preset('nope')
    data = dataclasses.asdict(P2RNetConfig.from_preset('small'))
    with pytest.raises(ValueError, match='unknown keys'):
        P2RNetConfig.from_mapping({**data, 'extra': 1})
    with pytest.raises(ValueError, match='lacks keys'):
        P2RNetConfig.from_mapping({k: v for k, v in data.items() if k != 'num_seeds'})
    with pytest.raises(ValueError, match='num_seeds must be of type int'):
        P2RNetConfig.from_mapping({**data, 'num_seeds': 2.5})
    with pytest.raises(ValueError, match='temporal_kernel'):
        P2RNetConfig.from_mapping({**data, 'temporal_kernel': 4})
    with pytest.raises(ValueError, match='num_proposals'):
        P2RNetConfig.from_mapping({**data, 'num_proposals': data['num_seeds'] + 1})
    with pytest.raises(ValueError, match='milestones'):
        dataclasses.replace(TrainConfig.from_preset('small'), milestones=(5, 3))
    with pytest.raises(ValueError, match='near_threshold'):
        dataclasses.replace(LossConfig.from_preset('small'), near_threshold=0.9)
    with pytest.raises(ValueError, match='nms_iou'):
        dataclasses.replace(DecodeConfig.from_preset('small'), nms_iou=1.5)
    with pytest.raises(ValueError, match='size_templates must be >= 1'):
        dataclasses.replace(DecodeConfig.from_preset('small'), size_templates=0)
    with pytest.raises(ValueError, match='floor_gap must be >= 0'):
        dataclasses.replace(DecodeConfig.from_preset('small'), floor_gap=-0.1)
    with pytest.raises(ValueError, match='P2RNetConfig'):
        P2RNet({'num_frames': 256})
