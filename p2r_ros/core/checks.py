"""Argument checks every layer shares, so a bad count reads the same wherever it is refused.

Python counts `True` as the integer 1, and numpy integers are not `int`; a count check written out
by hand tends to get one of the two wrong, which is why the modules call these instead.
"""

import numbers


def is_integer(value: object) -> bool:
    """True for a Python or numpy integer; False for a bool, which Python counts as one."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def require_count(value: object, name: str, minimum: int = 1) -> None:
    """A ValueError naming `name` unless `value` is an integer of at least `minimum`."""
    if not is_integer(value) or value < minimum:
        kind = {1: 'a positive integer', 0: 'a non-negative integer'}.get(minimum, f'an integer >= {minimum}')
        raise ValueError(f'{name} must be {kind}, got {value!r}')
