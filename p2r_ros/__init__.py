"""p2r_ros: P2R-Net (Pose2Room) for ROS 2, furniture layouts from human pose streams."""

__version__ = '0.1.0'
