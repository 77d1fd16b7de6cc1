"""Building blocks shared by the neck and the head (YOLOv8's Conv = Conv2d + BN + SiLU)."""

from __future__ import annotations

import torch
from torch import nn


class ConvBNAct(nn.Sequential):
    """Conv2d (no bias) + BatchNorm2d + SiLU, "same" padding.

    BN uses eps 1e-3 and momentum 0.03 as Ultralytics' ``initialize_weights`` sets them.
    """

    def __init__(self, c_in: int, c_out: int, k: int = 1, s: int = 1, groups: int = 1) -> None:
        super().__init__(
            nn.Conv2d(c_in, c_out, k, s, k // 2, groups=groups, bias=False),
            nn.BatchNorm2d(c_out, eps=1e-3, momentum=0.03),
            nn.SiLU(inplace=True),
        )


class CSPLite(nn.Module):
    """A small C2f-like block: split, two 3x3 convs with a residual on one half, concat, fuse.

    Used by the neck after each concatenation; it is the cheapest block that still mixes the
    two resolutions well enough for blob-like objects such as clouds.
    """

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.hidden = max(c_out // 2, 8)
        self.cv1 = ConvBNAct(c_in, 2 * self.hidden, 1)
        self.m = nn.Sequential(
            ConvBNAct(self.hidden, self.hidden, 3), ConvBNAct(self.hidden, self.hidden, 3)
        )
        self.cv2 = ConvBNAct(3 * self.hidden, c_out, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        a, b = self.cv1(x).chunk(2, dim=1)
        m = self.m(b) + b
        return self.cv2(torch.cat((a, b, m), dim=1))
