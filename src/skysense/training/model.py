"""The segmenter: an smp encoder -> PAN neck -> YOLOv8-seg head, and its factory.

Training mode returns the head's raw dict (what the loss needs). ``model.export = True``
makes ``forward`` return exactly Ultralytics' two export outputs::

    model = load_model("runs/x/best.pt")       # skysense.training.checkpoint, EMA weights, eval()
    model.export = True
    output0, output1 = model(images)            # (N, 4+nc+32, A), (N, 32, H/4, W/4)

``images`` is (N, C, H, W) float32 RGB (or 1 channel) in [0, 1], letterboxed with padding 114,
H and W multiples of 32.
"""

from __future__ import annotations

import torch
from torch import nn

from skysense.core.errors import ConfigError, ShapeError
from skysense.training.config import ModelConfig
from skysense.training.head import STRIDES, SegmentHead
from skysense.training.neck import PANNeck


def _build_encoder(name: str, in_channels: int) -> nn.Module:
    import segmentation_models_pytorch as smp

    try:
        # weights=None: smp never downloads; pretrained weights come from skysense.training
        # .pretrained (registry packages) when the config asks for them.
        return smp.encoders.get_encoder(name, in_channels=in_channels, depth=5, weights=None)
    except KeyError as exc:
        raise ConfigError(f"unknown encoder '{name}': {exc}") from exc


def _input_norm(cfg: ModelConfig) -> tuple[torch.Tensor, torch.Tensor] | None:
    """(mean, std) as (1, C, 1, 1) tensors for a pretrained encoder, None for random init."""
    if not cfg.pretrained:
        return None
    from skysense.training.pretrained import source

    src = source(cfg.pretrained)
    if cfg.encoder != src.encoder:
        raise ConfigError(
            f"pretrained weights '{cfg.pretrained}' fit encoder {src.encoder}, not {cfg.encoder}"
        )
    mean, std = torch.tensor(src.mean), torch.tensor(src.std)
    if cfg.in_channels == 1:  # the RGB filters summed: a gray value stands for R = G = B
        mean, std = mean.mean(0, keepdim=True), std.mean(0, keepdim=True)
    return mean.view(1, -1, 1, 1), std.view(1, -1, 1, 1)


class YoloSegModel(nn.Module):
    """Encoder (strides 8, 16, 32 taken from an smp encoder of depth 5) + PAN neck + Segment head.

    Args:
        cfg: the model configuration (``nc`` and ``in_channels`` included).
        init_weights: load ``cfg.pretrained``'s weights into the encoder (a new model); False
            when a checkpoint's weights follow (``load_model``), so its package is not needed.
    """

    def __init__(self, cfg: ModelConfig, init_weights: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        self.export = False
        self.encoder = _build_encoder(cfg.encoder, cfg.in_channels)
        norm = _input_norm(cfg)
        # not persistent: derived from the config, so checkpoints keep the same keys
        self.register_buffer("in_mean", None if norm is None else norm[0], persistent=False)
        self.register_buffer("in_std", None if norm is None else norm[1], persistent=False)
        if cfg.pretrained and init_weights:
            from skysense.training.pretrained import load_into_encoder

            load_into_encoder(self.encoder, cfg.pretrained, cfg.in_channels)
        enc_ch = tuple(self.encoder.out_channels[3:6])
        self.neck = PANNeck(enc_ch, cfg.neck_channels)
        self.head = SegmentHead(
            cfg.neck_channels, cfg.nc, cfg.reg_max, cfg.num_masks, cfg.proto_channels
        )
        self.stride = torch.tensor(STRIDES, dtype=torch.float32)

    def check_input(self, x: torch.Tensor) -> None:
        """(N, C, H, W) with C = in_channels and H, W multiples of 32, or a ShapeError saying so."""
        if x.ndim != 4 or x.shape[1] != self.cfg.in_channels or x.shape[2] % 32 or x.shape[3] % 32:
            raise ShapeError(
                "images",
                tuple(x.shape),
                ["N", self.cfg.in_channels, "H (multiple of 32)", "W (multiple of 32)"],
            )

    def forward(
        self, x: torch.Tensor
    ) -> dict[str, torch.Tensor] | tuple[torch.Tensor, torch.Tensor]:
        """Raw head dict, or (output0, output1) when ``self.export`` is set."""
        if not torch.jit.is_tracing() and not torch.compiler.is_compiling():
            self.check_input(x)
        if self.in_mean is not None:
            x = (x - self.in_mean) / self.in_std
        feats = self.encoder(x)[3:6]
        raw = self.head(self.neck(list(feats)))
        if self.export:
            return self.head.decode(raw), raw["proto"]
        return raw

    def decode(self, raw: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
        """(output0, output1) from a raw forward (what export mode returns)."""
        return self.head.decode(raw), raw["proto"]


#: arch name -> model class (the one registry; ``ModelConfig.arch`` picks from it).
MODELS: dict[str, type[nn.Module]] = {"yoloseg": YoloSegModel}


def create_model(cfg: ModelConfig, init_weights: bool = True) -> nn.Module:
    """Build the network named by ``cfg.arch``: random init, or ``cfg.pretrained``'s encoder.

    Raises:
        ConfigError: an unknown arch, listing the known ones.
    """
    cls = MODELS.get(cfg.arch)
    if cls is None:
        raise ConfigError(f"unknown model arch '{cfg.arch}' (known: {', '.join(sorted(MODELS))})")
    return cls(cfg, init_weights=init_weights)


def count_parameters(model: nn.Module) -> int:
    """Number of parameters (trainable or not)."""
    return sum(p.numel() for p in model.parameters())
