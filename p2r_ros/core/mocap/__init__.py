"""Motion-capture files (BVH, Xsens MVNX) to SMPL-22 joints in REP 103.

One job per module: `bvh.py` parses a BVH file and runs forward kinematics over all frames at
once; `mvnx.py` reads the segment positions of an MVNX file; `names.py` maps a source skeleton
onto SMPL-22 by joint names (and a user's joint map); `axes.py` finds units, up axis and
handedness and puts the floor at z = 0; `recording.py` joins them. numpy, the standard library
and PyYAML only: no torch, no rclpy.
"""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'MocapError': 'errors',
    **dict.fromkeys(('MocapRecording', 'load_bvh', 'load_mvnx'), 'recording'),
    **dict.fromkeys(('load_joint_map',), 'names'),
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
