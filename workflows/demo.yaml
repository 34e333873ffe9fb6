# The embedded demo: generated static-camera clips with exact ground truth (see data/README.md).
# Paths are relative to this file. Every setting not given here has its documented default.
name: demo
output: ../runs/demo
preset: default
demo:
  directory: ../data/demo
  clips: 3
  frames: 90
clips:
  - path: ../data/demo/street-*      # CDnet layout: input/ and groundtruth/ are found by themselves
ofs:
  every: 3                            # 30 OFS frames per clip
