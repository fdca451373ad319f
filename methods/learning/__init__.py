"""Learned saliency methods: SchellingFormer, PointNet++ and DGCNN (pure PyTorch, CPU friendly).

Everything that imports torch lives in this subpackage and in the three thin method modules
(`methods.schellingformer`, `methods.pointnet2_method`, `methods.dgcnn_method`); importing
`methods.learning` itself does not import torch.
"""
