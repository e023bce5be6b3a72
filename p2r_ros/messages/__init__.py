"""ROS messages without a node: topic names, the PoseArray wire format, layout markers and their
CDR encoding, and Azure Kinect body selection; shared by the node, bags and recordings.
"""

from p2r_ros.messages.k4a import K4ABodySelector
from p2r_ros.messages.markers import (
    MarkerSlots,
    MarkerStyle,
    layout_from_markers,
    layout_markers,
    sample_markers,
)
from p2r_ros.messages.poses import parse_pose_array, pose_array
from p2r_ros.messages.topics import LAYOUT_TOPIC, POSES_TOPIC, SAMPLES_TOPIC

__all__ = [
    'K4ABodySelector',
    'LAYOUT_TOPIC',
    'MarkerSlots',
    'MarkerStyle',
    'POSES_TOPIC',
    'SAMPLES_TOPIC',
    'layout_from_markers',
    'layout_markers',
    'parse_pose_array',
    'pose_array',
    'sample_markers',
]
