"""The separate training stage: Mask R-CNN static/dynamic from COCO instances (optional extra ``train``).

It reads only COCO JSON and images, so any COCO dataset works, ours or not. Layout after
torchvision's ``references/detection``: :mod:`training.data` (COCO to targets),
:mod:`training.model` (the network and its weights), :mod:`training.engine` (one epoch,
checkpoints), :mod:`training.train` (the paper's two-stage schedule), :mod:`training.predict`.
"""
