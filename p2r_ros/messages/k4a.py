"""Azure Kinect body tracking as pose input: one person's joints out of the driver's MarkerArray.

The Azure_Kinect_ROS_Driver publishes every joint of every tracked body in one MarkerArray, one
SPHERE per joint with id = body * 100 + joint (K4ABT joint order, the `k4abt32` layout), in the
depth camera's optical frame. The model needs one person in a z-up world
frame, so this picks a body, keeps following it while it is tracked, and maps its joints into the
world with a fixed sensor-to-world transform (tf2 is not on PyPI, so the transform is a parameter).
"""

from collections.abc import Sequence

import numpy as np

K4A_JOINTS = 32
_IDS_PER_BODY = 100
_ROOT = 0  # K4ABT PELVIS


def quaternion_matrix(quaternion: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation of a quaternion (x, y, z, w); it is normalised first."""
    x, y, z, w = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


class K4ABodySelector:
    """Follows one tracked body: `body_id` when >= 0, else the current one while it lasts, else the
    body whose pelvis is nearest the sensor (the person the sensor is watching most closely).
    """

    def __init__(self, sensor_to_world: Sequence[float], body_id: int = -1,
                 world_frame: str = 'world') -> None:
        pose = np.asarray(sensor_to_world, dtype=float)
        if pose.shape != (7,) or not np.isfinite(pose).all() or np.linalg.norm(pose[3:]) < 1e-6:
            raise ValueError('sensor_to_world must be [x, y, z, qx, qy, qz, qw] with a non-zero quaternion')
        self.sensor_to_world = tuple(float(v) for v in pose)
        self.body_id = int(body_id)
        self.world_frame = world_frame
        self.following: int | None = None
        self._rotation = quaternion_matrix(pose[3:])
        self._translation = pose[:3]

    def bodies(self, msg: object) -> dict[int, np.ndarray]:
        """Every body in a driver message: id -> (32, 3) joints in the sensor frame, NaN if absent."""
        out: dict[int, np.ndarray] = {}
        for marker in msg.markers:
            if marker.action != marker.ADD:
                continue
            body, joint = divmod(marker.id, _IDS_PER_BODY)
            if joint >= K4A_JOINTS or body < 0:
                continue
            points = out.setdefault(body, np.full((K4A_JOINTS, 3), np.nan))
            p = marker.pose.position
            points[joint] = (p.x, p.y, p.z)
        return out

    def select(self, msg: object, num_joints: int = K4A_JOINTS,
               sensor_to_world: Sequence[float] | None = None) -> tuple[object, np.ndarray] | None:
        """(stamp, (32, 3) world-frame joints) of the followed body, or None when it is not there.

        sensor_to_world, when given (a TF lookup for this message), replaces the fixed transform.
        """
        if num_joints != K4A_JOINTS or not msg.markers:
            return None
        bodies = self.bodies(msg)
        if self.body_id >= 0:
            chosen = self.body_id if self.body_id in bodies else None
        elif self.following in bodies:
            chosen = self.following
        else:
            seen = {b: float(np.linalg.norm(j[_ROOT])) for b, j in bodies.items()
                    if np.isfinite(j[_ROOT]).all()}
            chosen = min(seen, key=seen.get) if seen else None
        if chosen is None:
            return None
        self.following = chosen
        stamp = next(m.header.stamp for m in msg.markers if m.id // _IDS_PER_BODY == chosen)
        rotation, translation = self._rotation, self._translation
        if sensor_to_world is not None:
            rotation, translation = quaternion_matrix(sensor_to_world[3:]), np.asarray(sensor_to_world[:3])
        return stamp, bodies[chosen] @ rotation.T + translation
