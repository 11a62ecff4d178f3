# Per-airport paper config: KSEA only (random focal agents in training, as Amelia's single-airport configs).
name: paper_ksea
data: {data_root: data/amelia10, airports: [KSEA], split_type: day, focal: random}
train: {out_dir: runs/paper_ksea}
