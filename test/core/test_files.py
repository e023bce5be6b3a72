"""Outputs checked against inputs and each other before any work (core/files.check_outputs)."""

import pytest

from p2r_ros.core.files import check_outputs


def test_a_directory_output_may_lack_parents_a_file_output_may_not(tmp_path):
    """A run or dataset directory is made with its parents (`p2r train --out runs/small` in a
    fresh clone); a file is written into a directory that must exist."""
    check_outputs([], {'--out': tmp_path / 'runs' / 'small'}, directories=('--out',))
    assert not (tmp_path / 'runs').exists()  # checked, not made
    with pytest.raises(ValueError, match='is not a writable directory'):
        check_outputs([], {'--out': tmp_path / 'runs' / 'o.json'})
    (tmp_path / 'a_file').write_text('')
    with pytest.raises(ValueError, match='is not a writable directory'):
        check_outputs([], {'--out': tmp_path / 'a_file' / 'runs' / 'x'}, directories=('--out',))


def test_an_output_may_not_hold_an_input(tmp_path):
    source = tmp_path / 'data' / 'manifest.json'
    source.parent.mkdir()
    source.write_text('{}')
    with pytest.raises(ValueError, match='would overwrite the input'):
        check_outputs([source], {'--out': tmp_path / 'data'}, directories=('--out',))
    with pytest.raises(ValueError, match='both name'):
        check_outputs([], {'--out': tmp_path / 'o.json', '--render': tmp_path / 'o.json'})
