# p2r_node parameters (docs/NODE.md), written by `p2r params`. Load with
#   p2r_node --ros-args --params-file config/p2r_node.yaml
# "fixed" parameters are read once at start-up; the others can be changed while the node
# runs (ros2 param set, or the SetParameters service); values out of range are rejected
# with a reason.
p2r_node:
  ros__parameters:
    # fixed; pose_array (geometry_msgs/PoseArray on skeleton/poses) or k4a_marker_array (Azure Kinect body
    # tracking MarkerArray on body_tracking_data)
    input_type: pose_array
    # fixed; input QoS reliability: best_effort accepts any publisher, reliable only reliable ones
    input_reliability: best_effort
    # fixed; input QoS history depth: the pose callback only appends, so a deeper queue absorbs scheduling
    # hiccups without making outputs lag
    input_depth: 100
    # fixed; source joint order: smpl22, smplx55, unity53, xsens23 or k4abt32
    layout: smpl22
    # fixed; the source joint order by name; overrides layout when not empty
    joint_names: ['']
    # fixed; source axes: ros (REP 103, z up) or unity (y up, left-handed)
    convention: ros
    # K4A body to follow; -1 keeps the current one, else the nearest to the sensor
    body_id: -1
    # K4A: frame the sensor_to_world transform maps into
    world_frame: world
    # fixed; K4A: where the sensor pose comes from: parameter (sensor_to_world) or tf (a TF lookup per
    # message; needs tf2_ros, i.e. a real ROS install)
    transform_source: parameter
    # K4A: sensor-to-world transform [x, y, z, qx, qy, qz, qw] (no tf2 from PyPI)
    sensor_to_world: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]
    # fixed; seconds of poses the model sees
    window_s: 120.0
    # fixed; most frames held, whatever their span
    max_frames: 20000
    # fixed; frames stored per second at most (faster sources are thinned)
    store_rate_hz: 30.0
    # fixed; a longer pause in the input starts a new window
    max_gap_s: 5.0
    # fixed; stamps further back than this are a time jump that clears the window; nearer ones are dropped
    # as out of order
    jump_back_s: 2.0
    # inference ticks per second
    inference_rate_hz: 1.0
    # stored frames since the last inference before the next
    min_new_frames: 5
    # window span needed before the first inference
    min_window_s: 10.0
    # sampled layouts per inference, built only while p2r/layout_samples has subscribers
    num_samples: 10
    # seed of the sampled layouts
    sample_seed: 0
    # objectness a box needs to be published
    score_threshold: 0.5
    # when no pose has arrived for this long, the published layouts are deleted (0 = keep them)
    stale_timeout_s: 10.0
    # fixed; checkpoint NAME(.json|.safetensors); empty = the shipped weights
    model_path: ''
    # fixed; torch device (cpu or cuda)
    device: cpu
    # fixed; torch CPU threads for inference
    threads: 1
    # a box is published on p2r/layout once one of this many windows before gave one of its class nearby
    # (0 = every box as the model gives it), of those that share poses with it (a window started afresh
    # starts afresh): a box of one window alone is mostly the newest second read as a use (2: 0.31 -> 0.10
    # phantom boxes a minute of window on the furniture-free real motion, for one tick of delay;
    # docs/NODE.md)
    confirm_windows: 2
    # how close the earlier window's box of the class must be, centre to centre on the floor (as
    # map_match_distance_m)
    confirm_distance_m: 0.5
    # frame_id of the markers; empty = the input frame
    output_frame: ''
    # opacity of maximum-likelihood boxes
    box_alpha: 0.4
    # opacity of sampled-layout wireframes
    sample_alpha: 0.2
    # wireframe line width, m
    line_width: 0.02
    # label text height, m
    text_height: 0.15
    # marker lifetime; 0 = until replaced or deleted
    marker_lifetime_s: 0.0
    # fixed; seconds between /diagnostics messages
    diagnostics_period_s: 1.0
    # fixed; scene map JSON, loaded at start-up and saved atomically after every change (and by
    # ~/save_map), so a restart loses nothing; empty = kept in memory only
    map_file: ''
    # oriented-box IoU at which a window's box is a known object of its class (the decoder's own NMS
    # overlap: two boxes overlapping more are one object)
    map_match_iou: 0.1
    # or floor distance of the centres at which it is: small boxes (a lamp, a faucet) jitter off any IoU
    # from window to window
    map_match_distance_m: 0.5
    # the pelvis this close to an object's footprint could have used it: the window covers the spot, so
    # its boxes there (or their absence) are evidence
    map_reach_m: 1.0
    # away this long, the next approach is a new episode: overlapping windows see one stay a hundred
    # times, and each episode moves the belief once
    map_revisit_s: 10.0
    # an episode this short that gave no box is walking past, no miss: the model only sees furniture that
    # is used, and a short use often gives no box (30 s: map mAP@0.25 0.378 and recall 0.45 on the seven
    # house walks of docs/SCENE_MAP.md, 0.372 and 0.44 at 10 s)
    map_dwell_s: 30.0
    # the windows of an episode must give its box this long (each window counting the time since the one
    # before) for a hit, and each doubling of this plus the support is one hit more: a phantom box lasts a
    # few windows of the hundred that hold one stay (10 s: no object on the furniture-free real files of
    # docs/SCENE_MAP.md, 25 at 0 s); a box is held at most window_s, so a shorter window wants less
    map_support_s: 10.0
    # the footprint is shrunk by this before an upright pelvis inside it refutes the object (the box error
    # of a good box)
    map_pass_margin_m: 0.15
    # pelvis height over the feet, as a share of the person's standing height, that counts as walking
    # through, not sitting on
    map_upright_share: 0.85
    # belief update of an episode with a matching box, as a probability (log-odds added)
    map_hit: 0.7
    # belief update of an episode within reach with no box: weak, since the model misses most real objects
    # in most windows (0.45: map mAP@0.25 0.378 on the seven house walks of docs/SCENE_MAP.md; 0.3: 0.376)
    map_miss: 0.45
    # belief update of an upright crossing of the footprint: strong, nobody walks through furniture; one
    # crossing refutes an object seen once
    map_pass_through: 0.05
    # a new object's belief before its first episode counts: as likely as not
    map_initial: 0.5
    # an object whose belief falls below this is refuted: removed and its markers deleted
    map_delete_below: 0.12
    # objects at this belief or more are shown on p2r/scene (one hit from the initial 0.5 gives 0.7)
    map_publish_above: 0.6
    # beliefs stop here, so an object used for hours still falls after a few contrary episodes
    map_max_belief: 0.97
