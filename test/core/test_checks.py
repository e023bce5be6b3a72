"""The shared count checks: what counts as an integer, and the one wording of a refusal."""

import numpy as np
import pytest

from p2r_ros.core.checks import is_integer, require_count


@pytest.mark.parametrize('value', [0, 7, -3, np.int64(5), np.uint8(2)])
def test_python_and_numpy_integers_are_integers(value: object) -> None:
    assert is_integer(value)


@pytest.mark.parametrize('value', [True, False, np.bool_(True), 2.0, np.float32(1), '3', None])
def test_bools_floats_and_strings_are_not(value: object) -> None:
    assert not is_integer(value)


@pytest.mark.parametrize('value', [1, 40, np.int32(3)])
def test_a_positive_count_passes(value: object) -> None:
    require_count(value, 'batch')


@pytest.mark.parametrize('value', [0, -1, True, 1.0, '2'])
def test_a_count_below_one_or_of_another_type_names_itself(value: object) -> None:
    with pytest.raises(ValueError, match=r"^batch must be a positive integer, got "):
        require_count(value, 'batch')


def test_minimum_zero_admits_zero_and_says_non_negative() -> None:
    require_count(0, 'samples', minimum=0)
    with pytest.raises(ValueError, match=r"^samples must be a non-negative integer, got -1$"):
        require_count(-1, 'samples', minimum=0)


def test_another_minimum_is_written_out() -> None:
    require_count(2, 'max_frames', minimum=2)
    with pytest.raises(ValueError, match=r"^max_frames must be an integer >= 2, got 1$"):
        require_count(1, 'max_frames', minimum=2)
