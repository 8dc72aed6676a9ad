"""CNN encoder: 1/8-resolution, 128-channel features (UniMatch layout, instance norm without affine)."""
from __future__ import annotations

import torch
from torch import nn


class ResidualBlock(nn.Module):
    """3x3 conv -> IN -> ReLU -> 3x3 conv -> IN -> ReLU, plus (projected) shortcut, ReLU."""

    def __init__(self, in_planes: int, planes: int, stride: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(in_planes, planes, 3, stride=stride, padding=1, bias=False)
        self.conv2 = nn.Conv2d(planes, planes, 3, padding=1, bias=False)
        self.norm1 = nn.InstanceNorm2d(planes)
        self.norm2 = nn.InstanceNorm2d(planes)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = None
        if stride != 1 or in_planes != planes:
            self.downsample = nn.Sequential(nn.Conv2d(in_planes, planes, 1, stride=stride), nn.InstanceNorm2d(planes))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.relu(self.norm1(self.conv1(x)))
        y = self.relu(self.norm2(self.conv2(y)))
        if self.downsample is not None:
            x = self.downsample(x)
        return self.relu(x + y)


class CNNEncoder(nn.Module):
    """Image [B, 3, H, W] (ImageNet-normalized) -> features [B, 128, H/8, W/8]."""

    def __init__(self, output_dim: int = 128, dims: tuple[int, int, int] = (64, 96, 128)):
        super().__init__()
        self.conv1 = nn.Conv2d(3, dims[0], 7, stride=2, padding=3, bias=False)  # 1/2
        self.norm1 = nn.InstanceNorm2d(dims[0])
        self.relu1 = nn.ReLU(inplace=True)
        self.layer1 = nn.Sequential(ResidualBlock(dims[0], dims[0], 1), ResidualBlock(dims[0], dims[0], 1))  # 1/2
        self.layer2 = nn.Sequential(ResidualBlock(dims[0], dims[1], 2), ResidualBlock(dims[1], dims[1], 1))  # 1/4
        self.layer3 = nn.Sequential(ResidualBlock(dims[1], dims[2], 2), ResidualBlock(dims[2], dims[2], 1))  # 1/8
        self.conv2 = nn.Conv2d(dims[2], output_dim, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.relu1(self.norm1(self.conv1(x)))  # [B, 64, H/2, W/2]
        x = self.layer3(self.layer2(self.layer1(x)))  # [B, 128, H/8, W/8]
        return self.conv2(x)  # [B, 128, H/8, W/8]
