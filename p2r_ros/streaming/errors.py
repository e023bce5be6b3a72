"""The streaming layer's failures that callers tell apart: a frame the window refuses, a bad parameter."""


class RejectedFrameError(ValueError):
    """A source frame that cannot enter the window; `reason` is the short key it is counted under."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class ParameterError(ValueError):
    """A p2r_node parameter value, or a parameter file, that cannot configure the pipeline."""


class MapError(ValueError):
    """A scene map file, or a window, that the scene map cannot take (unreadable, of another format
    or class list, malformed, or in another frame).
    """
