"""The evaluator networks, in plain torch (torchvision does not import beside torch 2.13 here).

- `DenseNetEvaluator` ("densenet"): the paper's network (method_notes.md, Evaluators): three
  small residual stems (heightmap, target mask, action mask), stacked to 3 channels, into a
  DenseNet-121 feature trunk (no pretrained weights), then BN-ReLU-conv(1024 -> 128, 3x3),
  global max pool (the reference's MaxPool2d(20) fits only a 640 px input) and linear -> 1. One
  forward pass per candidate.
- `FastEvaluator` ("fast"): the candidates of one decision share their heightmap and target
  mask, so a small trunk runs once per observation, and each candidate reads a window of its
  features (and of the raw maps) sampled in its own gripper frame (`affine_grid` /
  `grid_sample`: centered on the candidate's pixel, turned by its angle) into a light head. The
  window turns with the action, so a rotated scene with a rotated action reads the same window
  (up to interpolation): the task's rotation symmetry is built in. Dex-Net's oriented crops and
  FC-GQ-CNN's shared encoders work the same way.

Inputs (both): `heightmap` (B, 1, H, W) metres above the table; `target_mask` (B, 1, H, W) 0/1;
the densenet also `action_mask` (N, 1, H, W); the fast net the candidates' `pixel` (N, 2)
(row, col) and `angle_rad` (N,) with the observation index `obs_index` (N,) of each.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

HEIGHT_SCALE_M = 0.1  # heights enter the networks in units of 10 cm


# ------------------------------------------------------------------ the paper's DenseNet-121
class ResidualStem(nn.Module):
    """conv3x3-BN-ReLU-conv3x3-BN plus identity, one channel in and out."""

    def __init__(self, channels: int = 1) -> None:
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn1 = nn.BatchNorm2d(channels)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(channels)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.bn2(self.conv2(F.relu(self.bn1(self.conv1(x))))))


class DenseLayer(nn.Module):
    def __init__(self, channels: int, growth: int, bottleneck: int) -> None:
        super().__init__()
        self.norm1 = nn.BatchNorm2d(channels)
        self.conv1 = nn.Conv2d(channels, bottleneck * growth, 1, bias=False)
        self.norm2 = nn.BatchNorm2d(bottleneck * growth)
        self.conv2 = nn.Conv2d(bottleneck * growth, growth, 3, padding=1, bias=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.conv1(F.relu(self.norm1(x)))
        return torch.cat([x, self.conv2(F.relu(self.norm2(y)))], 1)


class Transition(nn.Sequential):
    def __init__(self, channels: int, out: int) -> None:
        super().__init__(
            nn.BatchNorm2d(channels), nn.ReLU(), nn.Conv2d(channels, out, 1, bias=False), nn.AvgPool2d(2, 2)
        )


def densenet121_features(
    in_channels: int = 3, growth: int = 32, blocks=(6, 12, 24, 16), init: int = 64, bottleneck: int = 4
) -> tuple[nn.Sequential, int]:
    """DenseNet-121's feature trunk (Huang et al. 2017; torchvision's `features` layout) and its
    output channels (1024)."""
    layers: list[nn.Module] = [
        nn.Conv2d(in_channels, init, 7, stride=2, padding=3, bias=False),
        nn.BatchNorm2d(init),
        nn.ReLU(),
        nn.MaxPool2d(3, stride=2, padding=1),
    ]
    channels = init
    for i, n in enumerate(blocks):
        for _ in range(n):
            layers.append(DenseLayer(channels, growth, bottleneck))
            channels += growth
        if i != len(blocks) - 1:
            layers.append(Transition(channels, channels // 2))
            channels //= 2
    layers.append(nn.BatchNorm2d(channels))
    return nn.Sequential(*layers), channels


class DenseNetEvaluator(nn.Module):
    architecture = "densenet"

    def __init__(self, primitive: str = "grasp", input_px: int = 224) -> None:
        super().__init__()
        self.primitive = primitive
        self.input_px = input_px  # the maps are resized to this (area averaging) before the stems
        self.stems = nn.ModuleList([ResidualStem() for _ in range(3)])
        self.trunk, channels = densenet121_features(3)
        self.head = nn.Sequential(nn.BatchNorm2d(channels), nn.ReLU(), nn.Conv2d(channels, 128, 3, padding=1))
        self.value = nn.Linear(128, 1)

    def forward(self, heightmap: torch.Tensor, target_mask: torch.Tensor, action_mask: torch.Tensor) -> torch.Tensor:
        maps = (heightmap / HEIGHT_SCALE_M, target_mask, action_mask)
        if maps[0].shape[-1] != self.input_px:
            maps = tuple(F.interpolate(m, size=(self.input_px, self.input_px), mode="area") for m in maps)
        x = torch.cat([stem(c) for stem, c in zip(self.stems, maps)], 1)
        features = self.head(self.trunk(x))
        return self.value(torch.amax(features, dim=(2, 3)))[:, 0]


# ------------------------------------------------------------------ the fast evaluator
def conv_bn(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU())


class FastEvaluator(nn.Module):
    """Trunk once per observation, an oriented window per candidate (see the module docstring).
    The window is `window_px` heightmap pixels on a side (the open RG2 spans 68 px, a push's
    path 50 px beside its start), centered on the candidate for a grasp and reaching forward
    along the push for a push, read at `window_cells` x `window_cells` points."""

    architecture = "fast"

    def __init__(
        self, primitive: str = "grasp", width: int = 32, window_px: float = 96.0, window_cells: int = 20
    ) -> None:
        super().__init__()
        self.primitive = primitive
        self.window_px = window_px
        self.window_cells = window_cells
        # Stride 4 (56 x 56 at 224 px): the window also reads the raw maps at full resolution.
        self.trunk = nn.Sequential(
            conv_bn(2, 16, 2), conv_bn(16, width, 2), conv_bn(width, width), conv_bn(width, width)
        )
        head_in = width + 2  # trunk features, and the raw height and target mask in the window
        # No global pool in the head: where in the gripper's frame something lies (under the
        # jaws, between them, ahead of the push) is what decides, so the last map is flattened.
        side = (window_cells + 3) // 4
        self.head = nn.Sequential(
            nn.Conv2d(head_in, 24, 1, bias=False),
            nn.BatchNorm2d(24),
            nn.ReLU(),
            conv_bn(24, 32, 2),
            conv_bn(32, 32, 2),
            nn.Flatten(),
            nn.Linear(32 * side * side, 64),
            nn.ReLU(),
            nn.Linear(64, 1),
        )

    def windows(self, pixel: torch.Tensor, angle_rad: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
        """Sampling grids (N, window_cells, window_cells, 2) in normalised image coordinates:
        the candidate's frame, x along its jaw axis (grasp) or its push direction (push)."""
        h, w = size
        n = len(pixel)
        scale = self.window_px / torch.tensor([w, h], dtype=pixel.dtype, device=pixel.device)  # of the image
        c, s = torch.cos(angle_rad), torch.sin(angle_rad)
        # Pixel (row, col) maps to world (y, x): the action's world direction (c, s) is
        # (d_col, d_row) = (c, s) in the image, which is (x, y) in grid_sample's coordinates.
        theta = torch.zeros(n, 2, 3, dtype=pixel.dtype, device=pixel.device)
        theta[:, 0, 0], theta[:, 0, 1] = c * scale[0], -s * scale[0]
        theta[:, 1, 0], theta[:, 1, 1] = s * scale[1], c * scale[1]
        forward = 0.25 if self.primitive == "push" else 0.0  # a push's window reaches ahead of its start
        center_x = (pixel[:, 1] + 0.5) / w * 2 - 1 + forward * theta[:, 0, 0] * 2
        center_y = (pixel[:, 0] + 0.5) / h * 2 - 1 + forward * theta[:, 1, 0] * 2
        theta[:, 0, 2], theta[:, 1, 2] = center_x, center_y
        return F.affine_grid(theta, (n, 1, self.window_cells, self.window_cells), align_corners=False)

    def forward(
        self,
        heightmap: torch.Tensor,
        target_mask: torch.Tensor,
        pixel: torch.Tensor,
        angle_rad: torch.Tensor,
        obs_index: torch.Tensor | None = None,
    ) -> torch.Tensor:
        maps = torch.cat([heightmap / HEIGHT_SCALE_M, target_mask], 1)  # (B, 2, H, W)
        features = self.trunk(maps)
        grid = self.windows(pixel.to(maps.dtype), angle_rad.to(maps.dtype), maps.shape[-2:])
        n = len(pixel)
        if len(maps) == 1:  # one decision's candidates: a view of the one observation, no copies
            maps, features = maps.expand(n, -1, -1, -1), features.expand(n, -1, -1, -1)
        else:
            maps, features = maps[obs_index], features[obs_index]
        # The raw maps at full resolution and the trunk's features, each read in every window.
        raw = F.grid_sample(maps, grid, align_corners=False, padding_mode="zeros")
        feat = F.grid_sample(features, grid, align_corners=False, padding_mode="zeros")
        return self.head(torch.cat([feat, raw], 1))[:, 0]


ARCHITECTURES = {"fast": FastEvaluator, "densenet": DenseNetEvaluator}


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
