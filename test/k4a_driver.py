"""What the Azure Kinect ROS driver publishes, made by hand for the K4A adapter's tests."""

import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from p2r_ros.messages.k4a import K4A_JOINTS
from p2r_ros.messages.markers import stamp_to_msg


def driver_message(bodies: dict[int, np.ndarray], stamp_ns: int = 5_000_000_123) -> MarkerArray:
    """What the driver publishes: a SPHERE per joint, id = body * 100 + joint."""
    msg = MarkerArray()
    for body, joints in bodies.items():
        for j, p in enumerate(joints):
            m = Marker(id=body * 100 + j, type=Marker.SPHERE, action=Marker.ADD)
            m.header.stamp = stamp_to_msg(stamp_ns)
            m.header.frame_id = 'depth_camera_link'
            m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(v) for v in p)
            msg.markers.append(m)
    return msg


def body_at(distance: float) -> np.ndarray:
    return np.tile([0.0, 0.0, distance], (K4A_JOINTS, 1)) + np.arange(K4A_JOINTS)[:, None] * 0.01
