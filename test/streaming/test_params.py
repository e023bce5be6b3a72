"""The node's parameters: one definition, the documented file, and the checks offline runs share."""

from pathlib import Path

import pytest

from p2r_ros import cli
from p2r_ros.messages.markers import MarkerStyle
from p2r_ros.streaming.params import (
    PARAMS,
    defaults,
    load_params_file,
    make_map_settings,
    make_settings,
    make_style,
    make_window,
    params_file_text,
)
from p2r_ros.streaming.scene_map import MapSettings
from p2r_ros.streaming.stream import StreamSettings

CONFIG = Path(__file__).resolve().parents[2] / 'config' / 'p2r_node.yaml'


def test_the_documented_file_holds_every_parameter_at_its_default():
    assert load_params_file(CONFIG) == defaults()
    text = CONFIG.read_text()
    for param in PARAMS:  # every parameter is documented in the file, above its line
        assert f'    {param.name}: ' in text, param.name


def test_the_documented_file_is_the_one_p2r_params_writes(tmp_path):
    assert CONFIG.read_text() == params_file_text()
    assert cli.main(['params', '--out', str(tmp_path / 'mine.yaml')]) == 0
    assert load_params_file(tmp_path / 'mine.yaml') == defaults()


def test_component_defaults_are_the_parameter_defaults():
    values = defaults()
    assert make_settings(values) == StreamSettings()
    assert make_style(values) == MarkerStyle()
    assert make_map_settings(values) == MapSettings()
    assert (values['max_gap_s'], values['jump_back_s']) == (5.0, 2.0)  # as docs/NODE.md states them


def test_values_build_the_pipeline_objects():
    values = defaults()
    window = make_window(values)
    assert window.span_s == 0.0 and len(window) == 0
    assert make_settings(values).num_samples == values['num_samples']
    assert make_style({**values, 'box_alpha': 0.7}).box_alpha == 0.7


@pytest.mark.parametrize('body, message', [
    ('p2r_node:\n  ros__parameters:\n    window_seconds: 3.0\n', 'unknown p2r_node parameters'),
    ('p2r_node:\n  ros__parameters:\n    convention: sideways\n', 'convention must be one of ros, unity'),
    ('other_node:\n  ros__parameters: {}\n', 'no "p2r_node: ros__parameters:" block'),
    ('p2r_node: [1, 2\n', 'cannot read parameter file'),
])
def test_bad_parameter_files_are_refused_with_the_reason(tmp_path, body, message):
    path = tmp_path / 'params.yaml'
    path.write_text(body)
    with pytest.raises(ValueError, match=message):
        load_params_file(path)
