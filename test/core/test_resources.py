import pytest

from p2r_ros.core.resources import config_path, load_config


def test_generator_config_is_found_and_parsed():
    path = config_path('generator.yaml')
    assert path.name == 'generator.yaml' and path.parent.name == 'config'
    config = load_config('generator.yaml')
    assert config['internal_fps'] == 30 and config['store_fps'] == 5
    assert config['internal_fps'] % config['store_fps'] == 0


def test_missing_config_names_the_file():
    with pytest.raises(FileNotFoundError, match='nothing.yaml'):
        config_path('nothing.yaml')
