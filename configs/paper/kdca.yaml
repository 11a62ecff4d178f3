# Per-airport paper config: KDCA only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kdca
data: {data_root: data/amelia10, airports: [KDCA], split_type: day, focal: random}
train: {out_dir: runs/paper_kdca}
