"""The pipeline between poses and layouts, with no ROS graph in it: the sliding window, when
inference runs, the scene map of every window, and the node's parameters; the live node and
offline bag processing both run it.
"""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'MapError': 'errors',
    'ParameterError': 'errors',
    'RejectedFrameError': 'errors',
    'PARAMS': 'params',
    'defaults': 'params',
    'load_params_file': 'params',
    'MapSettings': 'scene_map',
    'SceneMap': 'scene_map',
    'Job': 'stream',
    'LayoutStream': 'stream',
    'PoseSource': 'stream',
    'StreamSettings': 'stream',
    'PoseWindow': 'window',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
