# Per-airport paper config: PANC only (random focal agents in training, as Amelia's single-airport configs).
name: paper_panc
data: {data_root: data/amelia10, airports: [PANC], split_type: day, focal: random}
train: {out_dir: runs/paper_panc}
