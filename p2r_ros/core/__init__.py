"""Conventions defined once and imported everywhere: classes, actions, the skeleton, frames and
boxes, trajectories and layouts, and safe file output.

Nothing here imports torch or rclpy; every other layer builds on these types. The names load on
first use, so that a console program's first module (core/entry.py, core/files.py: the standard
library only) is imported before numpy, and its signal handling is in place within a few tens of
milliseconds of start.
"""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    **dict.fromkeys(('ACTION_INDEX', 'ACTIONS', 'GRAB', 'INTERACTIONS'), 'actions'),
    **dict.fromkeys(('CLASS_INDEX', 'CLASSES', 'NUM_CLASSES', 'class_index'), 'classes'),
    **dict.fromkeys(('BOX_DIM', 'box_corners', 'box_iou', 'check_boxes', 'wrap_angle',
                     'yaw_rotation'), 'geometry'),
    **dict.fromkeys(('Box', 'Layout', 'Prediction'), 'layout'),
    **dict.fromkeys(('JOINT_NAMES', 'NUM_JOINTS', 'JointLayout', 'get_layout', 'layout_from_names'),
                    'skeleton'),
    'Trajectory': 'trajectory',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
