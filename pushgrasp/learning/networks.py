"""The push and grasp Q-networks of section 3.4.2 (the Q maps of eqs 38-39), over
``model.num_rotations`` = R rotations (the paper's 36) in batched tensor ops.

One :class:`PrimitiveQNet` per primitive (push, grasp), as in the paper: a colour trunk and a
depth trunk (DenseNet-121 by default), features concatenated channel-wise, two BN-ReLU-conv
blocks (VPG's head: BN-ReLU-1x1 conv to 64, BN-ReLU-1x1 conv to 1), then bilinear upsampling to
the heightmap. The heightmap is turned to the R orientations *before* the trunks and each
output turned back, as VPG does, but all rotations go through the trunks as one batch and every
rotation/resampling is one ``grid_sample`` over that batch: no Python loop over rotations.

Geometry (documented because the paper leaves it open):

- The action at rotation ``r`` has direction ``theta = r * 2 pi / R`` in the base frame, i.e.
  ``(d col, d row) = (cos theta, sin theta)`` on the heightmap. The trunks see a canvas whose
  +x (column) axis is that direction: ``canvas(u) = heightmap(R(theta) u)`` about the centre.
  So Q for rotation r of a heightmap equals Q for rotation 0 of the heightmap turned by
  ``-theta``, turned back by ``+theta`` (``tests/test_learning_networks.py`` checks it against
  OpenCV's warps), within interpolation error.
- The canvas is the heightmap resampled by ``trunk_scale`` and zero-padded (black, height 0 in
  raw units; the padding value is passed in normalised units) to a square that holds the
  heightmap at any angle: side ``ceil(224 * sqrt 2 * scale / stride) * stride``, 160 for scale
  0.5. Downsampling is a box filter (average pooling, then an exact 2x2 bilinear average), so
  no aliasing. VPG instead *upscales* 2x and pads to 640: 16x our pixels per trunk call.
- Turning back and upsampling: the trunk-grid Q map is turned back by one ``grid_sample``
  onto a grid 4x coarser than the heightmap (56 x 56, still finer than any trunk grid), then
  upsampled bilinearly to 224 x 224 (VPG's order: turn back, then upsample), with the trunk's
  half-pixel offset (``Trunk.offset``) corrected so Q pixel (row, col) refers to the same place
  at every rotation. A quarter turn of the heightmap gives exactly the quarter-turned map. For a
  training update only the executed pixels are resampled (``PrimitiveQNet.q_at``), with the same
  arithmetic as the full map.

Sizes: the paper preset keeps the paper's four DenseNet-121 trunks and drops the last
transition pool (``trunk_stride: 16``; no parameter changes, so ImageNet weights still load),
giving a 10 x 10 grid of 32-heightmap-pixel (6.4 cm) cells, upsampled bilinearly. The light
preset is a three-layer FCN at stride 8 (20 x 20 cells of 3.2 cm, VPG's output resolution).
Their speed, beside VPG's looped 640 x 640 layout: docs/PERFORMANCE_NOTES.md ("Q-networks");
precision and layout: ``learning.device``.

Batch normalisation (``batchnorm``): ``per_image`` (default) normalises each image by its own
statistics with the BN's learned scale and shift, which is exactly train-mode BatchNorm at batch
1, what VPG's code runs at every forward pass (computed in the input's dtype and layout with fp32
statistics, see :class:`PerImageBatchNorm2d`). It keeps the R rotations of one batch independent
of each other (a batch-statistics BN would mix them and break the rotation equivariance) and
makes acting and learning see the same function. ``batch`` is ordinary BatchNorm.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import nn

from pushgrasp.learning.config import ModelConfig

PRIMITIVES = ("push", "grasp")
OUT_POOL = 4  # heightmap pixels per cell of the grid Q is turned back on, before upsampling


def per_image_norm_reference(x: torch.Tensor, weight: torch.Tensor | None,
                             bias: torch.Tensor | None, eps: float) -> torch.Tensor:
    """Train-mode ``BatchNorm2d`` at batch 1, image by image, in fp32: the literal definition of
    :class:`PerImageBatchNorm2d` (VPG runs every forward pass this way), kept as its oracle."""
    out = [F.batch_norm(x[i:i + 1].float(), None, None, weight, bias, True, 0.0, eps)
           for i in range(x.shape[0])]
    return torch.cat(out).to(x.dtype)


class PerImageBatchNorm2d(nn.BatchNorm2d):
    """BatchNorm2d normalising each image by its own mean/variance (= train-mode BN at batch 1).

    Same parameters and buffers as ``nn.BatchNorm2d`` (state dicts load either way); the running
    statistics are kept but unused. Computed in the input's dtype and layout, with fp32
    statistics (torch's CPU and CUDA kernels accumulate bf16 in fp32), so no cast surrounds it:

    - NCHW: a group norm with one group per channel (one fused kernel, multi-threaded);
    - channels-last on a CPU: train-mode batch norm of each image on its own, whose channels-last
      kernel is multi-threaded over channels (a channels-last group norm with one channel per
      group runs single-threaded: 20-70x slower at DenseNet's widths).

    ``tests/test_learning_networks.py`` checks both against :func:`per_image_norm_reference`.
    """

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if x.is_contiguous() or x.device.type != "cpu":
            return F.group_norm(x, self.num_features, self.weight, self.bias, self.eps)
        if torch.is_grad_enabled():
            return torch.cat([F.batch_norm(x[i:i + 1], None, None, self.weight, self.bias, True,
                                           0.0, self.eps) for i in range(x.shape[0])])
        # no autograd (selection, labels): each image's result straight into its slice of the
        # output (the same kernel, bit for bit; saves the concatenation's copy, ~30%)
        out = torch.empty_like(x)
        mean = torch.empty(x.shape[1], device=x.device)
        invstd = torch.empty_like(mean)
        for i in range(x.shape[0]):
            torch.ops.aten.native_batch_norm.out(x[i:i + 1], self.weight, self.bias, None, None,
                                                 True, 0.0, self.eps, out=out[i:i + 1],
                                                 save_mean=mean, save_invstd=invstd)
        return out


def _use_per_image_bn(module: nn.Module) -> nn.Module:
    """Replace every ``nn.BatchNorm2d`` in ``module`` by :class:`PerImageBatchNorm2d`, in place."""
    for name, child in module.named_children():
        if isinstance(child, nn.BatchNorm2d) and not isinstance(child, PerImageBatchNorm2d):
            new = PerImageBatchNorm2d(child.num_features, eps=child.eps, momentum=child.momentum)
            new.load_state_dict(child.state_dict())
            setattr(module, name, new)
        else:
            _use_per_image_bn(child)
    return module


class Trunk(nn.Module):
    """A fully convolutional feature extractor: (B, 3, S, S) -> (B, C, S/stride, S/stride).

    ``offset``: canvas pixels by which output cell j's centre (at ``stride * j + c``) differs
    from the centre that an align_corners=False resampling assumes (``stride*j + (stride-1)/2``).
    """

    out_channels: int
    stride: int
    offset: float


class DenseNetTrunk(Trunk):
    """torchvision's DenseNet-121 ``features`` (random init), transition pools dropped per stride.

    Stem (7x7 conv s2, 3x3 max pool s2) maps output j to input 4j; each kept 2x2 average pool
    adds a half pixel, so cell j sits at ``stride*j + stride/2 - 2``: offset -1.5 canvas pixels
    at strides 8, 16 and 32.
    """

    def __init__(self, stride: int = 32) -> None:
        super().__init__()
        import torchvision

        features = torchvision.models.densenet121(weights=None).features
        drop = {32: (), 16: ("transition3",), 8: ("transition3", "transition2")}[stride]
        for name in drop:
            getattr(features, name).pool = nn.Identity()
        self.features = features
        self.out_channels, self.stride, self.offset = 1024, stride, -1.5

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)

    def load_pretrained(self, path: str) -> None:
        """Load a local torchvision DenseNet-121 state dict (whole model or ``features`` only)."""
        state = _load_state_dict_file(path)
        # old torchvision checkpoints name 'norm.1' what is now 'norm1' (as torchvision remaps)
        pattern = re.compile(r"^(.*denselayer\d+\.(?:norm|relu|conv))\.((?:[12])\.(?:weight|bias|"
                             r"running_mean|running_var))$")
        fixed = {}
        for key, value in state.items():
            m = pattern.match(key)
            key = m.group(1) + m.group(2) if m else key
            if key.startswith("classifier."):
                continue
            fixed[key[len("features."):] if key.startswith("features.") else key] = value
        missing, unexpected = self.features.load_state_dict(fixed, strict=False)
        missing = [k for k in missing if not k.endswith("num_batches_tracked")]
        if missing or unexpected:
            raise ValueError(f"model.pretrained_weights={path!r} is not a DenseNet-121 state dict: "
                             f"missing {missing[:5]}, unexpected {unexpected[:5]}")


class LightTrunk(Trunk):
    """A small FCN for CPUs: 3x3 conv-BN-ReLU layers, the first log2(stride) with stride 2.

    ``dilations`` (one per layer, default all 1) widen the receptive field of the stride-1 layers
    at no extra cost: the ``compact`` preset sees 22 cm around each 1.6 cm output cell.

    Every stride-2 layer (pad 1) maps output j to input 2j, so cell j sits at ``stride*j``:
    offset -(stride - 1)/2.
    """

    def __init__(self, channels: Sequence[int] = (16, 32, 64), stride: int = 8,
                 dilations: Sequence[int] | None = None) -> None:
        super().__init__()
        n_strided = stride.bit_length() - 1
        dilations = list(dilations) if dilations else [1] * len(channels)
        layers: list[nn.Module] = []
        c_in = 3
        for i, (c, dil) in enumerate(zip(channels, dilations, strict=True)):
            # padding = dilation keeps a stride-1 layer centred, so the offset below holds
            layers += [nn.Conv2d(c_in, c, 3, stride=2 if i < n_strided else 1, padding=dil,
                                 dilation=dil, bias=False), nn.BatchNorm2d(c),
                       nn.ReLU(inplace=True)]
            c_in = c
        self.features = nn.Sequential(*layers)
        self.out_channels, self.stride = c_in, stride
        self.offset = -(stride - 1) / 2.0

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.features(x)

    def load_pretrained(self, path: str) -> None:
        state = _load_state_dict_file(path)
        state = {k[len("features."):] if k.startswith("features.") else k: v
                 for k, v in state.items()}
        try:
            self.features.load_state_dict(state)
        except RuntimeError as exc:
            raise ValueError(f"model.pretrained_weights={path!r} does not fit the light trunk "
                             f"({exc})") from None


def _load_state_dict_file(path: str) -> dict[str, torch.Tensor]:
    path = os.path.expanduser(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"model.pretrained_weights={path!r}: no such file (give a local "
                                "state-dict file; nothing is downloaded)")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ValueError(f"model.pretrained_weights={path!r} could not be read as a torch state "
                         f"dict: {exc}") from None
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"model.pretrained_weights={path!r} holds a {type(state).__name__}, "
                         "not a state dict")
    return state


def make_trunk(cfg: ModelConfig) -> Trunk:
    """The trunk named by ``cfg.trunk``, with ``cfg.batchnorm`` and ``cfg.pretrained_weights``."""
    if cfg.trunk == "densenet121":
        trunk: Trunk = DenseNetTrunk(cfg.trunk_stride)
    elif cfg.trunk == "light":
        trunk = LightTrunk(cfg.light_channels, cfg.trunk_stride, cfg.light_dilations)
    else:
        raise ValueError(f"model.trunk={cfg.trunk!r} is unknown; choose densenet121 or light")
    if cfg.pretrained_weights:
        trunk.load_pretrained(cfg.pretrained_weights)  # type: ignore[attr-defined]
    if cfg.batchnorm == "per_image":
        _use_per_image_bn(trunk)
    return trunk


def canvas_size(size: int, scale: float, stride: int) -> int:
    """Side of the square trunk input that holds a ``size`` heightmap at any angle, at ``scale``."""
    return int(math.ceil(size * math.sqrt(2.0) * scale / stride - 1e-9)) * stride


def rotation_matrices(angles: torch.Tensor) -> torch.Tensor:
    """(B, 2, 2) rotation matrices in (x = column, y = row) coordinates."""
    c, s = torch.cos(angles), torch.sin(angles)
    return torch.stack([torch.stack([c, -s], -1), torch.stack([s, c], -1)], -2)


class PrimitiveQNet(nn.Module):
    """Q-network of one primitive: colour and depth trunks, concatenation, head, resampling."""

    pad: torch.Tensor  # buffer: the background heightmap value the canvas is padded with

    def __init__(self, cfg: ModelConfig, heightmap_size: int = 224,
                 pad_color: Sequence[float] = (0.0, 0.0, 0.0), pad_depth: float = 0.0) -> None:
        super().__init__()
        self.cfg = cfg
        self.color_trunk = make_trunk(cfg)
        self.depth_trunk = make_trunk(cfg)
        feat = self.color_trunk.out_channels + self.depth_trunk.out_channels
        hc = cfg.head_channels
        self.head = nn.Sequential(
            nn.BatchNorm2d(feat), nn.ReLU(inplace=True), nn.Conv2d(feat, hc, 1, bias=False),
            nn.BatchNorm2d(hc), nn.ReLU(inplace=True), nn.Conv2d(hc, 1, 1, bias=True))
        if cfg.batchnorm == "per_image":
            _use_per_image_bn(self.head)
        self.stride = self.color_trunk.stride
        self.pool = max(1, int(round(1.0 / cfg.trunk_scale)) // 2)
        pad = torch.tensor([*pad_color, pad_depth], dtype=torch.float32).view(1, 4, 1, 1)
        self.register_buffer("pad", pad, persistent=False)
        self.channels_last = False
        self.set_heightmap_size(heightmap_size)

    def set_heightmap_size(self, size: int) -> None:
        """Take ``size`` x ``size`` heightmaps from now on. The network is fully convolutional, so
        its weights do not depend on the size: only the canvas and the cached grids change."""
        for factor, what in ((self.pool, f"downsampling factor {self.pool} of "
                              f"model.trunk_scale={self.cfg.trunk_scale}"),
                             (OUT_POOL, f"output pooling {OUT_POOL}")):
            if size % factor:
                raise ValueError(f"heightmap size {size} is not divisible by the {what}")
        self.size = int(size)
        self.canvas = canvas_size(self.size, self.cfg.trunk_scale, self.stride)
        self._grids: dict[tuple[str, str], torch.Tensor] = {}

    # -- geometry ---------------------------------------------------------------------------
    @property
    def side(self) -> float:
        """Side of the canvas in heightmap pixels."""
        return self.canvas / self.cfg.trunk_scale

    def angles(self, rotations: torch.Tensor) -> torch.Tensor:
        return rotations.to(torch.float32) * (2.0 * math.pi / self.cfg.num_rotations)

    def rotate_in(self, x: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
        """(B or 1, 4, H, W) normalised heightmaps -> (B, 4, S, S) canvases turned per rotation."""
        b = rotations.shape[0]
        if self.pool > 1:
            x = F.avg_pool2d(x, self.pool)
        x = x - self.pad
        if x.shape[0] == 1 and b > 1:
            x = x.expand(b, -1, -1, -1)
        grid = self._grid("in", rotations, x.device)
        return F.grid_sample(x, grid, mode="bilinear", padding_mode="zeros",
                             align_corners=False) + self.pad

    def _grid(self, kind: str, rotations: torch.Tensor, device: torch.device) -> torch.Tensor:
        """Sampling grids of ``rotate_in`` / ``rotate_out``; those of all rotations are cached."""
        full = rotations.shape[0] == self.cfg.num_rotations and bool(
            (rotations.cpu() == torch.arange(self.cfg.num_rotations)).all())
        key = (kind, str(device))
        if full and key in self._grids:
            return self._grids[key]
        b = rotations.shape[0]
        if kind == "in":
            rot = rotation_matrices(self.angles(rotations).to(device))
            theta = torch.cat([rot * (self.side / self.size), torch.zeros(b, 2, 1, device=device)],
                              dim=2)
            grid = F.affine_grid(theta, [b, 4, self.canvas, self.canvas], align_corners=False)
        else:
            n = self.size // OUT_POOL
            grid = F.affine_grid(self._out_theta(rotations, device), [b, 1, n, n],
                                 align_corners=False)
        if full:
            self._grids[key] = grid
        return grid

    def _out_theta(self, rotations: torch.Tensor, device: torch.device) -> torch.Tensor:
        """Affine maps from heightmap coordinates to the trunk output grid, per rotation."""
        rot_t = rotation_matrices(self.angles(rotations).to(device)).transpose(1, 2)
        shift = -2.0 * self.color_trunk.offset / self.canvas
        trans = torch.full((rotations.shape[0], 2, 1), shift, device=device)
        return torch.cat([rot_t * (self.size / self.side), trans], dim=2)

    def rotate_out(self, q: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
        """(B, 1, h, w) trunk-grid Q -> (B, H, W) Q on the heightmap grid.

        Turned back by ``grid_sample`` onto a grid ``OUT_POOL`` times coarser than the heightmap
        (still finer than the trunk grid), then upsampled bilinearly (separable, cheap): VPG's
        order (turn back, then upsample), at a fraction of a full-resolution ``grid_sample``.
        """
        grid = self._grid("out", rotations, q.device)
        coarse = F.grid_sample(q, grid, mode="bilinear", padding_mode="border",
                               align_corners=False)
        return F.interpolate(coarse, size=(self.size, self.size), mode="bilinear",
                             align_corners=False)[:, 0]

    def sample_out(self, q: torch.Tensor, rotations: torch.Tensor, rows: torch.Tensor,
                   cols: torch.Tensor) -> torch.Tensor:
        """Q at pixels (rows[i], cols[i]) of map i, (B,): ``rotate_out`` at one pixel each."""
        b, n, dev = rotations.shape[0], self.size // OUT_POOL, q.device

        def taps(idx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            # F.interpolate(align_corners=False): source = (dst + 0.5) / factor - 0.5, >= 0
            src = ((idx.to(dev, torch.float32) + 0.5) / OUT_POOL - 0.5).clamp_min(0.0)
            lo = src.floor().clamp(max=n - 1)
            hi = (lo + 1).clamp(max=n - 1)
            return lo, hi, src - lo

        r0, r1, fr = taps(rows)
        c0, c1, fc = taps(cols)
        rr = torch.stack([r0, r0, r1, r1], 1)  # (B, 4) coarse-grid rows of the four taps
        cc = torch.stack([c0, c1, c0, c1], 1)
        wts = torch.stack([(1 - fr) * (1 - fc), (1 - fr) * fc, fr * (1 - fc), fr * fc], 1)
        v = torch.stack([(2 * cc + 1) / n - 1, (2 * rr + 1) / n - 1], -1)  # (B, 4, 2)
        theta = self._out_theta(rotations, dev)
        w = torch.einsum("bij,bkj->bki", theta[:, :, :2], v) + theta[:, None, :, 2]
        vals = F.grid_sample(q, w.view(b, 1, 4, 2), mode="bilinear", padding_mode="border",
                             align_corners=False).view(b, 4)
        return (vals * wts).sum(1)

    # -- forward ----------------------------------------------------------------------------
    def trunk_q(self, canvases: torch.Tensor) -> torch.Tensor:
        """(B, 4, S, S) canvases -> (B, 1, h, w) Q on the trunk grid, float32."""
        color = canvases[:, :3]
        depth = canvases[:, 3:4].expand(-1, 3, -1, -1)  # depth copied to 3 channels (VPG)
        if self.channels_last:
            color = color.contiguous(memory_format=torch.channels_last)
            depth = depth.contiguous(memory_format=torch.channels_last)
        feats = torch.cat([self.color_trunk(color), self.depth_trunk(depth)], dim=1)
        return self.head(feats).float()

    def forward(self, x: torch.Tensor, rotations: torch.Tensor | None = None) -> torch.Tensor:
        """Q maps of one heightmap ``x`` (1, 4, H, W) at ``rotations`` (default all): (R, H, W)."""
        if rotations is None:
            rotations = torch.arange(self.cfg.num_rotations, device=x.device)
        out = []
        for chunk in torch.split(rotations, self.cfg.rotation_chunk):
            out.append(self.rotate_out(self.trunk_q(self.rotate_in(x, chunk)), chunk))
        return out[0] if len(out) == 1 else torch.cat(out)

    def q_at(self, x: torch.Tensor, rotations: torch.Tensor, rows: torch.Tensor,
             cols: torch.Tensor) -> torch.Tensor:
        """Q of heightmaps ``x`` (B, 4, H, W) at one (rotation, row, col) each: (B,).

        The same function as ``forward(x[i:i+1])[rotation, row, col]``, computing the trunks at the
        given rotation only (a training update needs no other).
        """
        return self.sample_out(self.trunk_q(self.rotate_in(x, rotations)), rotations, rows, cols)


class PushGraspNet(nn.Module):
    """The two Q-networks, push (phi_p) and grasp (phi_g)."""

    def __init__(self, cfg: ModelConfig, heightmap_size: int = 224,
                 pad_color: Sequence[float] = (0.0, 0.0, 0.0), pad_depth: float = 0.0) -> None:
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        self.push = PrimitiveQNet(cfg, heightmap_size, pad_color, pad_depth)
        self.grasp = PrimitiveQNet(cfg, heightmap_size, pad_color, pad_depth)

    def set_heightmap_size(self, size: int) -> None:
        """Both networks take ``size`` x ``size`` heightmaps from now on (same weights)."""
        for net in (self.push, self.grasp):
            net.set_heightmap_size(size)

    def net(self, primitive: str) -> PrimitiveQNet:
        if primitive not in PRIMITIVES:
            raise ValueError(f"primitive must be one of {PRIMITIVES}, got {primitive!r}")
        return self.push if primitive == "push" else self.grasp

    def set_channels_last(self, on: bool) -> None:
        for net in (self.push, self.grasp):
            net.channels_last = on
        if on:
            self.to(memory_format=torch.channels_last)

    def forward(self, x: torch.Tensor, primitives: Sequence[str] = PRIMITIVES
                ) -> dict[str, torch.Tensor]:
        """Q maps (36, H, W) of one normalised heightmap ``x`` (1, 4, H, W) per primitive."""
        return {p: self.net(p)(x) for p in primitives}
