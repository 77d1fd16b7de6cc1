"""A light PAN/FPN neck over the encoder's stride 8, 16 and 32 maps."""

from __future__ import annotations

import torch
from torch import nn

from skysense.training.blocks import ConvBNAct, CSPLite


class PANNeck(nn.Module):
    """Top-down (FPN) then bottom-up (PAN) fusion of the encoder's stride 8, 16, 32 maps.

    Args:
        in_channels: encoder channels at strides 8, 16, 32.
        channels: output channels of P3, P4, P5.
    """

    def __init__(self, in_channels: tuple[int, int, int], channels: tuple[int, int, int]) -> None:
        super().__init__()
        c3, c4, c5 = channels
        self.lat5 = ConvBNAct(in_channels[2], c5, 1)
        self.lat4 = ConvBNAct(in_channels[1], c4, 1)
        self.lat3 = ConvBNAct(in_channels[0], c3, 1)
        self.up = nn.Upsample(scale_factor=2.0, mode="nearest")
        self.td4 = CSPLite(c5 + c4, c4)
        self.td3 = CSPLite(c4 + c3, c3)
        self.down3 = ConvBNAct(c3, c3, 3, 2)
        self.bu4 = CSPLite(c3 + c4, c4)
        self.down4 = ConvBNAct(c4, c4, 3, 2)
        self.bu5 = CSPLite(c4 + c5, c5)

    def forward(self, feats: list[torch.Tensor]) -> list[torch.Tensor]:
        x3, x4, x5 = feats
        p5 = self.lat5(x5)
        p4 = self.td4(torch.cat((self.up(p5), self.lat4(x4)), 1))
        p3 = self.td3(torch.cat((self.up(p4), self.lat3(x3)), 1))
        n4 = self.bu4(torch.cat((self.down3(p3), p4), 1))
        n5 = self.bu5(torch.cat((self.down4(n4), p5), 1))
        return [p3, n4, n5]
