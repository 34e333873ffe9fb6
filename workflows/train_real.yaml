# The paper's training schedule (Section IV): Mask R-CNN, ResNet-50-FPN, 2 classes (static, dynamic).
# Stage 1: backbone frozen, heads only, synthetic data, 50 epochs, lr 1e-3.
# Stage 2: 50 epochs, lr 1e-4, one model per variant: real, mix (real and synthetic 50/50), synth.
# Paths are relative to this file. Make the data first:
#   label run workflows/zurich.yaml                                   -> runs/zurich/instances_train.json
#   label import carla data/carla/train -o data/carla/instances.json --exclude-bottom 100
name: train-real
output: ../runs/train
data:
  real:
    - coco: ../runs/zurich/instances_train.json
  synth:
    - coco: ../data/carla/instances.json
model:
  backbone: resnet50
  weights: coco            # torchvision's COCO weights (needs the network), or a local .pt file
stage1: {epochs: 50, lr: 0.001, data: synth}
stage2: {epochs: 50, lr: 0.0001, variants: [real, mix, synth]}
batch_size: 2
device: auto               # a GPU when present, else the CPU
