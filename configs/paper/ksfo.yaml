# Per-airport paper config: KSFO only (random focal agents in training, as Amelia's single-airport configs).
name: paper_ksfo
data: {data_root: data/amelia10, airports: [KSFO], split_type: day, focal: random}
train: {out_dir: runs/paper_ksfo}
