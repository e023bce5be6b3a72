"""rosbag2 files (MCAP and sqlite3): reading and writing them, recordings of pose streams, and
the node's pipeline run over a bag on bag time (`process_bag`).
"""

from p2r_ros.core.lazy import lazy_attributes

_MODULES = {
    'BagError': 'errors',
    'BagMessage': 'bag',
    'BagWriter': 'bag',
    'bag_topics': 'bag',
    'read_messages': 'bag',
    'OfflineResult': 'offline',
    'process_bag': 'offline',
    'read_ground_truth': 'recording',
    'write_recording': 'recording',
}
__all__ = sorted(_MODULES)
__getattr__ = lazy_attributes(__name__, _MODULES)
