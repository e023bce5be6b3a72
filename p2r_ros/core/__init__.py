"""Conventions defined once and imported everywhere: classes, actions, the skeleton, frames and
boxes, trajectories and layouts, and safe file output.

Nothing here imports torch or rclpy; every other layer builds on these types.
"""

from p2r_ros.core.actions import ACTION_INDEX, ACTIONS, GRAB, INTERACTIONS
from p2r_ros.core.classes import CLASS_INDEX, CLASSES, NUM_CLASSES, class_index
from p2r_ros.core.geometry import BOX_DIM, box_corners, box_iou, check_boxes, wrap_angle, yaw_rotation
from p2r_ros.core.layout import Box, Layout, Prediction
from p2r_ros.core.skeleton import JOINT_NAMES, NUM_JOINTS, JointLayout, get_layout, layout_from_names
from p2r_ros.core.trajectory import Trajectory

__all__ = [
    'ACTIONS',
    'ACTION_INDEX',
    'BOX_DIM',
    'Box',
    'CLASSES',
    'CLASS_INDEX',
    'GRAB',
    'INTERACTIONS',
    'JOINT_NAMES',
    'JointLayout',
    'Layout',
    'NUM_CLASSES',
    'NUM_JOINTS',
    'Prediction',
    'Trajectory',
    'box_corners',
    'box_iou',
    'check_boxes',
    'class_index',
    'get_layout',
    'layout_from_names',
    'wrap_angle',
    'yaw_rotation',
]
