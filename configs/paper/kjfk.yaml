# Per-airport paper config: KJFK only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kjfk
data: {data_root: data/amelia10, airports: [KJFK], split_type: day, focal: random}
train: {out_dir: runs/paper_kjfk}
