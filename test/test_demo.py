"""`p2r demo`, the README's first command: the bundled recordings through the node's pipeline."""

import json

import numpy as np

from p2r_ros.bags.bag import bag_topics
from p2r_ros.bags.recording import read_ground_truth
from p2r_ros.cli import main
from p2r_ros.core.classes import CLASSES
from p2r_ros.core.resources import share_path


def test_bundled_recordings_are_small_and_carry_what_the_demo_needs():
    house, bedroom, demo = (share_path('examples', name) for name in (
        'house_30hz.mcap', 'bedroom_30hz.mcap', 'pose2room_demo_5hz.mcap'))
    for bag in (house, bedroom, demo):
        assert bag.stat().st_size <= 5_000_000
    for generated in (house, bedroom):
        assert bag_topics(generated) == {'/skeleton/poses': 'geometry_msgs/msg/PoseArray',
                                         '/p2r/ground_truth': 'visualization_msgs/msg/MarkerArray'}
    assert bag_topics(demo) == {'/skeleton/poses': 'geometry_msgs/msg/PoseArray'}
    # The house's ground truth spans both of its rooms: objects more than 5 m apart.
    boxes, labels = read_ground_truth(house)
    assert len(labels) == 9 and np.ptp(boxes[:, 0]) > 5.0 and {'bed', 'toilet'} <= set(labels)


def test_demo_writes_markers_layouts_pictures_and_the_table(tmp_path, capsys):
    out = tmp_path / 'demo'
    assert main(['demo', '--out', str(out)]) == 0
    printed = capsys.readouterr().out
    assert '| object | best predicted box | 3D IoU | found |' in printed
    assert 'objects found (same class, 3D IoU >= 0.25)' in printed
    for stem in ('layout', 'pose2room'):
        assert (out / f'{stem}.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert '<html' in (out / f'{stem}.html').read_text()[:200].lower()
        layout = json.loads((out / f'{stem}.json').read_text())
        assert len(layout['samples']) == 10 and layout['classes'][0] == 'bed'
        # The scene map of the whole recording beside the last layout, as p2r predict --out writes.
        assert layout['map']['objects'] and {o['label'] for o in layout['map']['objects']} <= set(CLASSES)
        topics = bag_topics(out / f'{stem}.mcap')
        assert {'/skeleton/poses', '/p2r/layout', '/p2r/layout_samples', '/p2r/scene'} <= set(topics)
