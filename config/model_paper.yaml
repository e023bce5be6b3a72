# P2R-Net at the paper's sizes (Pose2Room supplementary A; official p2rnet_train.yaml), on our
# 22-joint SMPL skeleton. For GPU training and for the efficiency comparison with `small`.
model:
  num_frames: 768           # N: the window is resampled to this many frames
  pose_channels: 64         # d1
  temporal_neighbours: 20   # k: root displacements to frames -k/2 .. k/2-1
  gcn_blocks: 6
  gcn_channels: 64
  temporal_kernel: 3
  max_hop: 5                # K = 11 adjacency kernels
  frame_channels: 256       # d2
  num_seeds: 512            # M
  seed_time_share: 0.5      # half the seeds even in time, half even in root arc length
  seed_min_path: 0.05       # m: shorter root paths count as standing still
  num_proposals: 128        # V
  cluster_radius: 0.3       # m, ball query
  cluster_size: 16
  head_channels: 128
  num_modes: 100            # P
  num_draws: 100            # N_s: draws averaged into one sampled hypothesis (the top of the
                            # paper's 1-100; fewer left every hypothesis worse than the ML layout)
  scene_context: false      # as the paper: proposals see only their votes
  interaction_head: false   # as the paper: no per-frame interaction head, no evidence gate
train:
  batch_size: 8
  lr: 1.0e-3
  weight_decay: 0.0
  epochs: 180
  milestones: [80, 120, 160]
  gamma: 0.1
loss:
  vote_weight: 10.0
  objectness_weight: 5.0
  center_weight: 10.0
  size_weight: 10.0
  heading_weight: 10.0
  class_weight: 1.0
  vote_distance: 1.0        # t_d, m
  near_threshold: 0.3       # m
  far_threshold: 0.6        # m
  negative_weight: 0.1
  positive_weight: 0.9
  interaction_votes: true   # a seed in an interaction votes for its object, not the nearest box
  interaction_weight: 0.0   # no interaction head to train
  class_balance: 0.5        # class weights (count / mean)^-0.5: rare classes count more
decode:
  min_size: 0.01            # m
  max_size: 10.0            # m
  root_margin: 1.0          # m: keep a box only if some root position is within it grown by this
  nms_iou: 0.1              # class-agnostic, axis-aligned hulls
  size_templates: 3         # typical sizes per class, k-means of the training targets' log sizes
  size_prior: 0.85          # a box's log size: 0.85 the nearest of its class's, 0.15 its own
  floor_gap: 1.0            # m: a floor-class box with its bottom this near the floor stands on it
  free_path: true           # drop a non-seat box the upright root path crosses or a foot stood in
  free_path_margin: 0.1     # m: ...the footprint shrunk by this on every side
  seat_evidence: true       # a chair, bench, sofa or bed needs a resting body over it
  seat_evidence_margin: 0.3 # m: ...within the box grown by this on every side
  seat_completion: true     # a seat box under a resting body in an interaction that has none
  interaction_gate: false   # objectness alone scores a box
  objectness_scale: 1.0     # calibration: objectness = sigmoid(scale * logit(p) + shift),
  objectness_shift: 0.0     # fitted on validation by `p2r calibrate` (1, 0: the network's own)
  publish_threshold: 0.5    # objectness of published layouts (t_o)
  eval_threshold: 0.05      # objectness of evaluated detections
