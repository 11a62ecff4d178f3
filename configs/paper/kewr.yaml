# Per-airport paper config: KEWR only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kewr
data: {data_root: data/amelia10, airports: [KEWR], split_type: day, focal: random}
train: {out_dir: runs/paper_kewr}
