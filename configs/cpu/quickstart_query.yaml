# The quickstart with the paper's learned-query decoder (docs/decisions.md): the comparison run
# for the route decoder (same data, same budget). Simulated traffic only.
name: quickstart_query
data:
  airports: [KMDW]
  split_type: day
  scene_stride: 5
  max_scenes_per_split: 4000
  max_val_scenes: 600
  # Training (and validation) focal agents as AmeliaTF's critical runs draw them: one of the scene's 5 most critical
  # agents, drawn anew every epoch. Fixed 5-epoch A/B against random focal agents, two seeds: critical mFDE@50
  # 110.9 -> 100.0 / 112.2 -> 95.7 m, random 65.9 -> 62.0 / 67.6 -> 61.4 m, turning lateral hit 0.655 -> 0.642 /
  # 0.627 -> 0.619 (docs/decisions.md, "Critical training agents"). Testing is unchanged: random and critical
  # focal agents.
  focal: amelia_top5
  focal_redraw: true
sampler:
  name: prs
  forward_depth: {taxiway: 10, runway: 10, hold_line: 10}
  backward_depth: 2
scenes:
  segment_neighbors: 8
model:
  decoder: query
  hidden_dim: 64
  num_heads: 4
  dropout: 0.0
train:
  lr: 0.001
  batch_size: 32
  max_epochs: 30
  # A time-bounded run: the lr is held, then annealed over the budget's last 30 % (warmup-stable-decay shape,
  # training/lr_schedule.py), so the run ends at a low lr instead of at its peak; fixed 5-epoch A/Bs of the route
  # decoder: turning mFDE@50 and lateral hit better with each seed (docs/decisions.md, "Annealed lr").
  lr_schedule: cosine
  lr_decay_from: 0.7
  lr_patience: 1  # used by lr_schedule: plateau (the paper configs)
  min_lr: 1.0e-6
  max_minutes: 8.0
  # keep the built scenes in memory after the first epoch (~0.3 GB estimated here): 1.04 -> 1.23 steps/s measured
  cache_scenes: 8000
  out_dir: runs/quickstart_query
