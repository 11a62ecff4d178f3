# Per-airport paper config: KBOS only (random focal agents in training, as Amelia's single-airport configs).
name: paper_kbos
data: {data_root: data/amelia10, airports: [KBOS], split_type: day, focal: random}
train: {out_dir: runs/paper_kbos}
