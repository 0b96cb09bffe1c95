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

For inference, :func:`fold_batchnorm` merges every batch norm into the layer before it, and
the max pools of the folded network skip work that cannot change their result
(:func:`max_pool`).

One addition to the paper's network: the unit-sphere normalisation throws away how big a
segment is, and size is what tells a night stand from a dresser, a stool from a table or a
bed from a bathtub in a single view (the paper's own pipeline measures height and
footprint for the same reason). With ``n_size = 4`` the pooled feature is joined by
:func:`size_features` -- the log of the segment's height and of its two footprint extents
in metres, plus a flag -- before the classifier head. All zeros means "size unknown"
(clouds not in metres, such as ModelNet's); training drops the sizes now and then so the
network also answers without them.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


def normalize(points: np.ndarray) -> np.ndarray:
    """Centre on the mean and scale into the unit sphere (the ModelNet protocol)."""
    p = np.asarray(points, dtype=np.float32)
    p = p - p.mean(axis=0, keepdims=True)
    r = float(np.sqrt((p**2).sum(axis=1).max()))
    return p / max(r, 1e-6)


def resample(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly ``n`` of the points, in random order: a subset without repeats when there are
    enough, else every point once plus random repeats. The one resampling rule of training
    data and inference (so a cloud is drawn the same way in both)."""
    if len(points) >= n:
        return points[rng.choice(len(points), n, replace=False)]
    extra = rng.choice(len(points), n - len(points), replace=True)
    return np.concatenate([points, points[extra]])[rng.permutation(n)]


SIZE_FEATURES = 4  # log height, log major and minor footprint extent, "known" flag
SIZE_RANGE_M = (0.03, 8.0)  # extents outside this are not furniture in metres: size unknown
_SIZE_FLOOR_M = 0.02  # log floor: a flat or thin segment still gets a finite feature
_Q = (0.01, 0.99)  # robust extents: flying pixels and stray points do not stretch them


def normalize_with_scale(points: np.ndarray) -> tuple[np.ndarray, float]:
    """:func:`normalize` and the radius it divided by (metres for a metric cloud)."""
    p = np.asarray(points, dtype=np.float32)
    p = p - p.mean(axis=0, keepdims=True)
    r = max(float(np.sqrt((p**2).sum(axis=1).max())), 1e-6)
    return p / r, r


def size_features(points: np.ndarray | torch.Tensor) -> torch.Tensor:
    """(B, N, 3) or (N, 3) clouds in metres, +z up -> (B, 4) or (4,) size features.

    Height is the 1st-99th percentile spread of z; the footprint extents are the same spread
    along the principal axes of the horizontal coordinates (closed-form 2 x 2 PCA), so the
    features do not depend on yaw or position. A cloud whose extents fall outside
    :data:`SIZE_RANGE_M` gets all zeros (unknown)."""
    x = torch.as_tensor(points, dtype=torch.float32)
    single = x.ndim == 2
    if single:
        x = x[None]
    xy = x[..., :2] - x[..., :2].mean(dim=1, keepdim=True)
    cxx, cyy = (xy[..., 0] ** 2).mean(1), (xy[..., 1] ** 2).mean(1)
    cxy = (xy[..., 0] * xy[..., 1]).mean(1)
    theta = 0.5 * torch.atan2(2 * cxy, cxx - cyy)
    c, s = torch.cos(theta)[:, None], torch.sin(theta)[:, None]  # major axis of the footprint
    along = xy[..., 0] * c + xy[..., 1] * s
    across = xy[..., 1] * c - xy[..., 0] * s
    q = quantiles(torch.stack([x[..., 2], along, across], dim=1), _Q)
    ext = q[1] - q[0]  # (B, 3): height, major, minor
    lo, hi = SIZE_RANGE_M
    known = ((ext[:, 0] >= lo) & (ext[:, 0] <= hi) & (ext[:, 1] >= lo) & (ext[:, 1] <= hi)
             & (ext[:, 2] <= hi)).to(x.dtype)  # the minor extent may be thin (a wall-hung shelf)
    feats = torch.cat([torch.log(ext.clamp_min(_SIZE_FLOOR_M)), ext.new_ones(ext.shape[0], 1)], dim=1)
    feats = feats * known[:, None]
    return feats[0] if single else feats


def quantiles(v: torch.Tensor, q: tuple[float, ...]) -> torch.Tensor:
    """``torch.quantile(v, q, dim=-1)`` (linear interpolation, NaN where a row has one), the
    same numbers by the same steps, with the sort done by numpy: torch's CPU sort of the
    classify stage's (9, 3, 384) array took 0.64 ms here, numpy's 0.07 ms (measured here, one
    thread; tests/test_pointnet.py compares the two)."""
    s = torch.from_numpy(np.sort(v.detach().numpy(), axis=-1))  # NaN sorts last, as in torch
    last = s.shape[-1] - 1
    ranks = torch.tensor(q, dtype=v.dtype) * last
    ranks = ranks.expand(*s.shape[:-1], len(q)).masked_fill(s[..., -1:].isnan(), last)
    below = ranks.long()
    out = s.gather(-1, below).lerp_(s.gather(-1, ranks.ceil().long()), ranks - below)
    return out.movedim(-1, 0)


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


# Rows (points x clouds) per GEMM of a pooled layer in folded inference (:func:`max_pool`):
# 768 x 256 channels (width 0.25) x 4 bytes = 0.8 MB, pooled while it is in the core's cache.
# Measured here (2 GHz EPYC, 512 KB L2, one thread) on the real Kinect frame's batch (9
# clouds x 2 views x 384 points), network forward median: 768 rows 11.6 ms, 384 rows 12.2,
# 1,536 rows 12.2, one GEMM with ReLU after the max 13.3, the plain layers 15.7 ms.
POOL_ROWS = 768


def max_pool(mlp: nn.Sequential, x: torch.Tensor) -> torch.Tensor:
    """``mlp(x).amax(dim=1)``: a per-point MLP of Dense layers, then the max over the points.

    In folded inference (no batch norm left, no gradient) the last layer is Linear + ReLU,
    and ReLU is monotone, so max(ReLU(h)) = ReLU(max(h)): ReLU goes on the (B, C) maxima, not
    on every point's (B, N, C) features (the widest array of the network); and that last
    Linear runs on a few clouds at a time (:data:`POOL_ROWS`) so each block is pooled
    while still in cache. Every cloud's features are the same GEMM rows either way, so the
    numbers are the same (tests/test_pointnet.py checks)."""
    last = mlp[-1]
    if mlp.training or torch.is_grad_enabled() or not isinstance(last.bn, nn.Identity) or not last.relu:
        return mlp(x).amax(dim=1)
    for layer in list(mlp)[:-1]:
        x = layer(x)
    b, n = x.shape[0], x.shape[1]
    lin = last.linear
    out = x.new_empty(b, lin.out_features)
    k = max(1, POOL_ROWS // max(n, 1))
    for i in range(0, b, k):
        torch.amax(lin(x[i : i + k]), dim=1, out=out[i : i + k])
    return out.relu_()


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
        g = max_pool(self.point, x)  # amax: no argmax indices, measured 7x faster than max()
        return (self.out(self.head(g)) + self.eye).reshape(-1, self.k, self.k)


class PointNet(nn.Module):
    """PointNet classifier over (B, N, 3) normalised points -> (logits (B, n_classes), A_feat).

    With ``n_size > 0`` the forward pass also takes (B, n_size) :func:`size_features`
    (zeros, "unknown", when left out)."""

    def __init__(self, n_classes: int, width: float = 0.25, feature_transform: bool = True,
                 tnet_points: int | None = 128, dropout: float = 0.3, n_size: int = 0):
        super().__init__()
        self.config = dict(n_classes=n_classes, width=width, feature_transform=feature_transform,
                           tnet_points=tnet_points, dropout=dropout, n_size=n_size)
        self.n_size = n_size
        c64 = _c(64, width)
        self.tnet_points = tnet_points
        self.input_tnet = TNet(3, width)
        self.mlp1 = nn.Sequential(Dense(3, c64), Dense(c64, c64))
        self.feature_tnet = TNet(c64, width) if feature_transform else None
        self.mlp2 = nn.Sequential(Dense(c64, c64), Dense(c64, _c(128, width)), Dense(_c(128, width), _c(1024, width)))
        self.head = nn.Sequential(Dense(_c(1024, width) + n_size, _c(512, width)), nn.Dropout(dropout),
                                  Dense(_c(512, width), _c(256, width)), nn.Dropout(dropout),
                                  nn.Linear(_c(256, width), n_classes))

    def _subset(self, x: torch.Tensor) -> torch.Tensor:
        n = self.tnet_points
        if n is None or x.shape[1] <= n:
            return x
        # points arrive in random order (resampled), so the first n are a random subset
        return x[:, :n]

    def forward(self, x: torch.Tensor, size: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor | None]:
        t_in = self.input_tnet(self._subset(x))
        x = torch.bmm(x, t_in)
        x = self.mlp1(x)
        t_feat = None
        if self.feature_tnet is not None:
            t_feat = self.feature_tnet(self._subset(x))
            x = torch.bmm(x, t_feat)
        x = max_pool(self.mlp2, x)
        if self.n_size:
            if size is None:
                size = x.new_zeros(x.shape[0], self.n_size)
            x = torch.cat([x, size], dim=1)
        return self.head(x), t_feat


def load_widened(model: PointNet, state: dict) -> None:
    """Load ``state`` into ``model`` where the model's head takes more inputs (size features
    added to a model trained without them) or gives more outputs (the ``other`` class added
    last): new input columns start at zero, so the warm-started network computes exactly
    what the old one did; a new output starts with zero weights and the old outputs' mean
    bias, so it begins as one more class among equals and the old outputs keep their ranks."""
    own = model.state_dict()
    merged = {}
    for k, v in state.items():
        if k in own and own[k].shape != v.shape:
            if own[k].ndim == 2 and own[k].shape[0] == v.shape[0] and own[k].shape[1] > v.shape[1]:
                w = torch.zeros_like(own[k])
                w[:, : v.shape[1]] = v
                v = w
            elif own[k].ndim == 2 and own[k].shape[1] == v.shape[1] and own[k].shape[0] > v.shape[0]:
                w = torch.zeros_like(own[k])
                w[: v.shape[0]] = v
                v = w
            elif own[k].ndim == 1 and own[k].shape[0] > v.shape[0]:
                b = torch.full_like(own[k], float(v.mean()))
                b[: v.shape[0]] = v
                v = b
            else:
                raise ValueError(f"cannot load {k}: {tuple(v.shape)} into {tuple(own[k].shape)}")
        merged[k] = v
    model.load_state_dict(merged)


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


class FoldedForward:
    """``model(x, size)[0]`` of a folded model (:func:`fold_batchnorm`) in inference, with the
    layers called as ``F.linear`` on their own weights rather than through their modules:
    the same operations in the same order, so the same logits (tests/test_pointnet.py), at
    less set-up a call. Measured here, one thread, thread time, median of 100: a batch of 18
    clouds (9 segments x 2 views, as the real Kinect frame) 5.97 -> 5.39 ms, of 9 2.46 -> 2.07,
    of 3 1.31 -> 0.93: about 0.4 ms less a call, whatever its size."""

    def __init__(self, model: PointNet):
        denses = [m for m in model.modules() if isinstance(m, Dense)]
        if model.training or any(not isinstance(d.bn, nn.Identity) or not d.relu for d in denses):
            raise ValueError("FoldedForward needs a folded model in eval mode (fold_batchnorm)")
        self.model = model

        def plan(seq: nn.Sequential) -> list[tuple[torch.Tensor, torch.Tensor]]:
            return [(d.linear.weight, d.linear.bias) for d in seq if isinstance(d, Dense)]

        def tnet(t: TNet | None):
            if t is None:
                return None
            return plan(t.point), plan(t.head), (t.out.weight, t.out.bias), t.eye, t.k

        self.t_in, self.t_feat = tnet(model.input_tnet), tnet(model.feature_tnet)
        self.mlp1, self.mlp2 = plan(model.mlp1), plan(model.mlp2)
        self.head = plan(model.head)
        last = model.head[-1]
        self.out = (last.weight, last.bias)

    @staticmethod
    def _dense(x: torch.Tensor, layers) -> torch.Tensor:
        for w, b in layers:
            x = F.linear(x, w, b).relu_()
        return x

    @classmethod
    def _pool(cls, x: torch.Tensor, layers) -> torch.Tensor:
        """:func:`max_pool` of a folded per-point MLP."""
        x = cls._dense(x, layers[:-1])
        w, b = layers[-1]
        n_clouds, n = x.shape[0], x.shape[1]
        out = x.new_empty(n_clouds, w.shape[0])
        k = max(1, POOL_ROWS // max(n, 1))
        for i in range(0, n_clouds, k):
            torch.amax(F.linear(x[i : i + k], w, b), dim=1, out=out[i : i + k])
        return out.relu_()

    def _tnet(self, x: torch.Tensor, t) -> torch.Tensor:
        point, head, (w, b), eye, k = t
        g = self._dense(self._pool(x, point), head)
        return (F.linear(g, w, b) + eye).reshape(-1, k, k)

    def __call__(self, x: torch.Tensor, size: torch.Tensor | None = None) -> torch.Tensor:
        m = self.model
        x = torch.bmm(x, self._tnet(m._subset(x), self.t_in))
        x = self._dense(x, self.mlp1)
        if self.t_feat is not None:
            x = torch.bmm(x, self._tnet(m._subset(x), self.t_feat))
        x = self._pool(x, self.mlp2)
        if m.n_size:
            if size is None:
                size = x.new_zeros(x.shape[0], m.n_size)
            x = torch.cat([x, size], dim=1)
        return F.linear(self._dense(x, self.head), *self.out)


def n_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
