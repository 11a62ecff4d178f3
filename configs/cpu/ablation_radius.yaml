# Sampler ablation (CPU scale): the quickstart model with the 'radius' context sampler.
name: ablation_radius
data: {airports: [KMDW], split_type: day, scene_stride: 5, max_scenes_per_split: 3000}
sampler: {name: radius, forward_depth: {taxiway: 10, runway: 10, hold_line: 10}, backward_depth: 2, topk: 50, radius_m: 300.0}
scenes: {segment_neighbors: 8}
model: {hidden_dim: 64, num_heads: 4, dropout: 0.0}
train: {lr: 0.001, batch_size: 32, max_epochs: 30, lr_patience: 1, min_lr: 1.0e-6, max_minutes: 10.0, out_dir: runs/ablation_radius}
