"""The live ROS 2 executables: `p2r_node` (poses in, layouts out) and `p2r_replay` (a bag onto topics)."""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'P2RNode': 'node',
    'Replayer': 'replay',
    'ros_process': 'process',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
