"""PointNet (Qi et al., CVPR 2017) with both T-Nets, a width setting, and BN folding.

The seed paper classifies segments with PointNet trained on ModelNet40. This is the same
architecture -- input T-Net (3 x 3), shared per-point MLP 64-64, feature T-Net (64 x 64)
with the orthogonality regulariser ||I - A A^T||^2 (weight 0.001 in the paper), MLP
64-128-1024, max pool, classifier 512-256-k with dropout 0.3 -- with every layer width
multiplied by ``width`` so that a narrow model can be traded for speed (issue #3's
target is 2 ms per segment on one CPU thread, about 20 times cheaper than the paper's
model).

Two more choices made for speed, both measured in benchmarks/classify.py:

* per-point layers are :class:`torch.nn.Linear` on (B, N, C) arrays (one GEMM each,
  the same maths as the paper's 1 x 1 convolutions);
* the T-Nets may look at a random subset of ``tnet_points`` points: they predict one
  global transform, which a few hundred points determine as well as all of them, and
  they cost two thirds of the network.

For inference, :func:`fold_batchnorm` merges every batch norm into the layer before it.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn


def normalize(points: np.ndarray) -> np.ndarray:
    """Centre on the mean and scale into the unit sphere (the ModelNet protocol)."""
    p = np.asarray(points, dtype=np.float32)
    p = p - p.mean(axis=0, keepdims=True)
    r = float(np.sqrt((p**2).sum(axis=1).max()))
    return p / max(r, 1e-6)


def _c(channels: int, width: float) -> int:
    return max(8, int(round(channels * width)))


class Dense(nn.Module):
    """Linear + batch norm (+ ReLU) on (..., C) arrays; ``fold()`` merges the BN in."""

    def __init__(self, c_in: int, c_out: int, relu: bool = True):
        super().__init__()
        self.linear = nn.Linear(c_in, c_out)
        self.bn: nn.Module = nn.BatchNorm1d(c_out)
        self.relu = relu

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.linear(x)
        if not isinstance(self.bn, nn.Identity):
            shape = x.shape
            x = self.bn(x.reshape(-1, shape[-1])).reshape(shape)
        return x.relu_() if self.relu else x  # in place: saves an allocation per layer

    @torch.no_grad()
    def fold(self) -> None:
        if isinstance(self.bn, nn.Identity):
            return
        bn = self.bn
        scale = bn.weight / torch.sqrt(bn.running_var + bn.eps)
        self.linear.weight.mul_(scale[:, None])
        self.linear.bias.copy_((self.linear.bias - bn.running_mean) * scale + bn.bias)
        self.bn = nn.Identity()


class TNet(nn.Module):
    """Predicts a k x k transform from the points (k = 3 input, k = 64 w features)."""

    def __init__(self, k: int, width: float):
        super().__init__()
        self.k = k
        self.point = nn.Sequential(Dense(k, _c(64, width)), Dense(_c(64, width), _c(128, width)),
                                   Dense(_c(128, width), _c(1024, width)))
        self.head = nn.Sequential(Dense(_c(1024, width), _c(512, width)), Dense(_c(512, width), _c(256, width)))
        self.out = nn.Linear(_c(256, width), k * k)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)  # start at the identity transform
        self.register_buffer("eye", torch.eye(k).reshape(1, k * k), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        g = self.point(x).amax(dim=1)  # amax: no argmax indices, measured 7x faster than max()
        return (self.out(self.head(g)) + self.eye).reshape(-1, self.k, self.k)


class PointNet(nn.Module):
    """PointNet classifier over (B, N, 3) normalised points -> (logits (B, n_classes), A_feat)."""

    def __init__(self, n_classes: int, width: float = 0.25, feature_transform: bool = True,
                 tnet_points: int | None = 128, dropout: float = 0.3):
        super().__init__()
        self.config = dict(n_classes=n_classes, width=width, feature_transform=feature_transform,
                           tnet_points=tnet_points, dropout=dropout)
        c64 = _c(64, width)
        self.tnet_points = tnet_points
        self.input_tnet = TNet(3, width)
        self.mlp1 = nn.Sequential(Dense(3, c64), Dense(c64, c64))
        self.feature_tnet = TNet(c64, width) if feature_transform else None
        self.mlp2 = nn.Sequential(Dense(c64, c64), Dense(c64, _c(128, width)), Dense(_c(128, width), _c(1024, width)))
        self.head = nn.Sequential(Dense(_c(1024, width), _c(512, width)), nn.Dropout(dropout),
                                  Dense(_c(512, width), _c(256, width)), nn.Dropout(dropout),
                                  nn.Linear(_c(256, width), n_classes))

    def _subset(self, x: torch.Tensor) -> torch.Tensor:
        n = self.tnet_points
        if n is None or x.shape[1] <= n:
            return x
        # points arrive in random order (resampled), so the first n are a random subset
        return x[:, :n]

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor | None]:
        t_in = self.input_tnet(self._subset(x))
        x = torch.bmm(x, t_in)
        x = self.mlp1(x)
        t_feat = None
        if self.feature_tnet is not None:
            t_feat = self.feature_tnet(self._subset(x))
            x = torch.bmm(x, t_feat)
        x = self.mlp2(x).amax(dim=1)
        return self.head(x), t_feat


def feature_transform_regularizer(t: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of ||I - A A^T||_F^2 (the paper's L_reg)."""
    k = t.shape[1]
    eye = torch.eye(k, device=t.device, dtype=t.dtype)
    return ((eye - torch.bmm(t, t.transpose(1, 2))) ** 2).sum(dim=(1, 2)).mean()


def fold_batchnorm(model: PointNet) -> PointNet:
    """An inference copy with every batch norm merged into the preceding layer (eval mode)."""
    folded = copy.deepcopy(model).eval()
    for m in folded.modules():
        if isinstance(m, Dense):
            m.fold()
    return folded


def n_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
