"""The canonical skeleton (SMPL-22), named source layouts mapped onto it, and frame conventions.

Everything in p2r_ros speaks the 22 SMPL body joints in REP 103 coordinates (x forward, y left, z up,
metres). Source skeletons with other joint sets, and Unity-convention data (y up, left-handed), are
converted here and nowhere else.
"""

JOINT_NAMES: tuple[str, ...] = (
    'pelvis', 'left_hip', 'right_hip', 'spine1', 'left_knee', 'right_knee', 'spine2',
    'left_ankle', 'right_ankle', 'spine3', 'left_foot', 'right_foot', 'neck', 'left_collar',
    'right_collar', 'head', 'left_shoulder', 'right_shoulder', 'left_elbow', 'right_elbow',
    'left_wrist', 'right_wrist',
)
NUM_JOINTS: int = len(JOINT_NAMES)
JOINT_INDEX: dict[str, int] = {name: i for i, name in enumerate(JOINT_NAMES)}
ROOT: int = 0

# Parent of each joint in the SMPL kinematic tree (-1 for the root).
PARENTS: tuple[int, ...] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
# Bones as (parent, child) pairs, one per non-root joint.
BONES: tuple[tuple[int, int], ...] = tuple((p, c) for c, p in enumerate(PARENTS) if p >= 0)
