"""The one failure type of the motion-capture readers."""


class MocapError(ValueError):
    """A BVH or MVNX file (or a joint map for one) that cannot become a trajectory.

    The message is one line that names the file and, where there is one, the line or frame, so
    that `p2r` reports it as `p2r: error: ...` and a caller can catch it by name.
    """
