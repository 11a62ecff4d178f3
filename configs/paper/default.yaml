# The paper's scale (DESCENT, Amelia-10) with this project's route decoder (below): D = 128, 4+4 encoder layers,
# 3 decoder layers, k = 4 modes, PRS depth 20, AdamW lr 1e-4, batch 128, ReduceLROnPlateau x0.1 until lr 1e-8.
# Meant for a GPU machine.
name: paper_default
data:
  data_root: data/amelia10
  airports: [KBOS]
  split_type: day
  focal: random
model:
  hidden_dim: 128
  num_heads: 8
  motion_layers: 4
  scene_layers: 4
  decoder_depth: 3
  num_modes: 4
  # Not in the paper (docs/decisions.md): mode candidates anchored on the directed graph's
  # routes; `decoder: query` is the paper's learned-query decoder.
  decoder: route
  # Not in the paper, off (docs/decisions.md): modes as deviations from constant velocity.
  velocity_anchor: false
loss:
  nll_weight: 1.0
  cls_weight: 1.0
  sdf_weight: 0.1
  # Not in the paper: a smooth-L1 term on the best mode (the NLL alone barely moved the means); 0 = paper loss.
  reg_weight: 1.0
train:
  lr: 1.0e-4
  batch_size: 128
  max_epochs: 100
  lr_factor: 0.1
  lr_patience: 2
  min_lr: 1.0e-8
  out_dir: runs/paper_default
