# The paper's setting for the Zurich recordings (Zhou et al., Section III-B): short clips from a
# static camera, 5 query frames per clip, the `paper` preset's values. Put the recordings under
# data/zurich/ (videos, or folders of frames); see data/README.md. Paths are relative to this file.
name: zurich
output: ../runs/zurich
preset: paper
clips:
  - path: ../data/zurich/*          # every video file and frame folder there is one clip
ofs:
  every: 6                          # every 6th source frame into the OFS
tfs:
  count: 5                          # 5 query frames per clip, evenly spaced
export:
  category: dynamic
  split: {val_fraction: 0.2, seed: 0}
