# Per-airport paper config: KMDW only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kmdw
data: {data_root: data/amelia10, airports: [KMDW], split_type: day, focal: random}
train: {out_dir: runs/paper_kmdw}
