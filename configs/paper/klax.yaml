# Per-airport paper config: KLAX only (random focal agents in training, as Amelia's single-airport configs).
name: paper_klax
data: {data_root: data/amelia10, airports: [KLAX], split_type: day, focal: random}
train: {out_dir: runs/paper_klax}
