"""The topic names of p2r_ros's ROS interface, defined once for the node, bags and recordings.

The node's topics are relative, so that a namespace or a remapping moves them (docs/NODE.md);
recordings write the absolute names a node in the root namespace subscribes to.
"""

POSES_TOPIC = 'skeleton/poses'
K4A_TOPIC = 'body_tracking_data'
LAYOUT_TOPIC = 'p2r/layout'
SAMPLES_TOPIC = 'p2r/layout_samples'
SCENE_TOPIC = 'p2r/scene'
DIAGNOSTICS_TOPIC = '/diagnostics'

RECORDED_POSES_TOPIC = '/' + POSES_TOPIC
GROUND_TRUTH_TOPIC = '/p2r/ground_truth'
