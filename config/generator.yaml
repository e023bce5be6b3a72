# Defaults of `p2r generate`: the household-activity generator (docs/DATASET.md).
internal_fps: 30          # motion is synthesised at this rate
store_fps: 5              # the paper's rate; `--fps` asks for another divisor of internal_fps
sequences_per_shard: 100  # one .npz shard holds this many sequences
sequences_per_room: 20    # default rooms = ceil(sequences / sequences_per_room)
max_targets: 10
max_attempts: 4           # a sequence failing a validity check is regenerated with a fresh draw
splits:
  s1_test_fraction: 0.2   # sequence level, 4:1 train/test
  s1_val_fraction: 0.1    # of the S1 training sequences
  s2_test_fraction: 0.0714  # room level: held-out rooms holding about 1/14 of the sequences
  s2_val_fraction: 0.0714   # another set of held-out rooms for validation
