# Multi-airport joint training on all ten Amelia-10 airports (balanced as in Amelia: each airport cut to the
# smallest airport's scene count; set balanced: false to use everything). Critical focal agents, as Amelia's seen-all.
name: paper_joint_all
data:
  data_root: data/amelia10
  airports: [KBOS, KDCA, KEWR, KJFK, KLAX, KMDW, KMSY, KSEA, KSFO, PANC]
  balanced: true
  focal: amelia_top5
train: {out_dir: runs/paper_joint_all}
