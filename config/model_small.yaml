# P2R-Net sized for CPUs, the shipped default: 4 x 32-channel ST-GCN blocks, 128 frames, 329 k
# parameters with the scene context (296 k without; paper: 1.38 M on our 22 joints). 128 frames
# rather than 256: a third less time per window (no parameter depends on the frame count).
# Measured on one core (bench/compare_checkpoints.py, the bedroom recording's 2-minute windows):
# the maximum-likelihood layout of a window (resampling, encode, decode, NMS) 11.6 ms, with 10
# sampled layouts 17.3 ms. docs/BENCHMARKS.md has the figures and their spread.
model:
  num_frames: 128           # N: the window is resampled to this many frames
  pose_channels: 32         # d1
  temporal_neighbours: 20   # k: root displacements to frames -k/2 .. k/2-1
  gcn_blocks: 4
  gcn_channels: 32
  temporal_kernel: 3
  max_hop: 2                # K = 5 adjacency kernels
  frame_channels: 128       # d2
  num_seeds: 128            # M
  seed_time_share: 0.5      # half the seeds even in time, half even in root arc length
  seed_min_path: 0.05       # m: shorter root paths count as standing still
  num_proposals: 64         # V
  cluster_radius: 0.3       # m, ball query
  cluster_size: 16
  head_channels: 64
  num_modes: 50             # P
  num_draws: 100            # N_s: draws averaged into one sampled hypothesis (the top of the
                            # paper's 1-100; fewer left every hypothesis worse than the ML layout)
  scene_context: true       # whole-window features added to each proposal's (not in the paper)
  interaction_head: true    # per-frame "in an interaction" logits, the evidence behind a box
train:
  # One epoch of 2000 training sequences is 250 steps, ~70 s on 2 cores: 60 epochs is ~1.2 h of
  # steps, ~1.5 h with data loading and validation. Scale epochs with the dataset size.
  batch_size: 8
  lr: 1.0e-3
  weight_decay: 0.0
  epochs: 60
  milestones: [40, 52]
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
  interaction_weight: 2.0   # per-frame interaction head, binary cross-entropy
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
  interaction_gate: true    # a box's score is objectness x the evidence of an interaction
  objectness_scale: 1.0     # calibration: objectness = sigmoid(scale * logit(p) + shift),
  objectness_shift: 0.0     # fitted on validation by `p2r calibrate` (1, 0: the network's own)
  publish_threshold: 0.5    # objectness of published layouts (t_o)
  eval_threshold: 0.05      # objectness of evaluated detections
