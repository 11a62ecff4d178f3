# Per-airport paper config: KMSY only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kmsy
data: {data_root: data/amelia10, airports: [KMSY], split_type: day, focal: random}
train: {out_dir: runs/paper_kmsy}
