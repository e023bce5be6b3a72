"""The inference layer's failures that callers tell apart: a bad checkpoint, input or window.

All are ValueErrors, so a command reports any of them as one line; a caller that can recover from
one (a node skipping a window, a tool trying the next file) catches it by name.
"""


class CheckpointError(ValueError):
    """Weights or their JSON half that cannot be loaded: missing, truncated, foreign or malformed."""


class InputError(ValueError):
    """A pose file (.npy, .npz) that cannot become a Trajectory."""


class WindowError(ValueError):
    """A window of poses the model cannot run on (too short, no pelvis, times out of order)."""
