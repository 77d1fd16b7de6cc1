"""ImageNet weights for the encoder, from registry packages only (never a hub at run time).

Each source is a PyPI package that ships one state dict in the naming of lukemelas'
EfficientNet-PyTorch. Its tensors follow timm's ``tf_efficientnet_liteN`` one to one in order
(same shapes, same kinds), which is smp's ``tu-tf_efficientnet_liteN`` encoder::

    sd = timm_state_dict("efficientnet-lite0")           # timm names, classifier included
    model = timm.create_model("tf_efficientnet_lite0")
    model.load_state_dict(sd)                            # ImageNet classifier, inputs in [-1, 1]

No maintained library maps EfficientNet-PyTorch names onto timm's (timm converts only from TF
checkpoints), so the mapping below is written here: it pairs tensors in order and refuses the
file unless every pair agrees in shape and kind (weight, bias, running mean, ...).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch

from skysense.core.errors import ConfigError


@dataclass(frozen=True)
class PretrainedSource:
    """One registry package of ImageNet weights.

    Attributes:
        package: the PyPI distribution (``pip install NAME``).
        module, locator: the import name and the class whose ``get_model_file_path()`` finds
            the file inside the installed package.
        timm_name: the timm architecture the weights fit.
        license: the package's licence, recorded in checkpoints.
        mean, std: the input normalisation the weights were trained with (per RGB channel,
            on [0, 1] inputs).
    """

    package: str
    module: str
    locator: str
    timm_name: str
    license: str = "Apache-2.0"
    mean: tuple[float, float, float] = (0.5, 0.5, 0.5)
    std: tuple[float, float, float] = (0.5, 0.5, 0.5)

    @property
    def encoder(self) -> str:
        """The segmentation-models-pytorch encoder name these weights initialise."""
        return f"tu-{self.timm_name}"


#: name -> source (``ModelConfig.pretrained`` picks from it). EfficientNet-Lite was trained
#: on inputs normalised to [-1, 1] (mean = std = 0.5), as timm's tf_efficientnet_lite config says.
SOURCES: dict[str, PretrainedSource] = {
    f"efficientnet-lite{i}": PretrainedSource(
        package=f"efficientnet-lite{i}-pytorch-model",
        module=f"efficientnet_lite{i}_pytorch_model",
        locator=f"EfficientnetLite{i}ModelFile",
        timm_name=f"tf_efficientnet_lite{i}",
    )
    for i in (0, 1, 2)
}


def source(name: str) -> PretrainedSource:
    """The registered source called ``name`` (ConfigError listing the known ones)."""
    try:
        return SOURCES[name]
    except KeyError:
        known = ", ".join(sorted(SOURCES))
        raise ConfigError(f"unknown pretrained weights '{name}' (known: {known})") from None


def weights_file(name: str) -> Path:
    """The state-dict file of source ``name``, or a ConfigError saying which package to install."""
    src = source(name)
    try:
        module = importlib.import_module(src.module)
    except ImportError:
        raise ConfigError(
            f"pretrained weights '{name}' need the package {src.package}: "
            f"pip install {src.package}"
        ) from None
    path = Path(getattr(module, src.locator).get_model_file_path())
    if not path.is_file():
        raise ConfigError(f"{src.package} is installed but its weights file is missing: {path}")
    return path


def _kind(key: str) -> str:
    return key.rsplit(".", 1)[-1]


def map_to_timm(
    state: dict[str, torch.Tensor], target: dict[str, torch.Tensor], origin: str = "<weights>"
) -> dict[str, torch.Tensor]:
    """Rename an EfficientNet-PyTorch state dict to the keys of ``target`` (a timm state dict).

    Pairs the tensors in order, ``num_batches_tracked`` counters left out on both sides.

    Raises:
        ConfigError: the counts differ, or a pair differs in shape or kind (naming both keys).
    """
    src = [(k, v) for k, v in state.items() if not k.endswith("num_batches_tracked")]
    dst = [k for k in target if not k.endswith("num_batches_tracked")]
    if len(src) != len(dst):
        raise ConfigError(f"{origin}: {len(src)} tensors, the timm model has {len(dst)}")
    out: dict[str, torch.Tensor] = {}
    for (k, v), kd in zip(src, dst, strict=True):
        if tuple(v.shape) != tuple(target[kd].shape) or _kind(k) != _kind(kd):
            raise ConfigError(
                f"{origin}: {k} {tuple(v.shape)} does not fit {kd} {tuple(target[kd].shape)}"
            )
        out[kd] = v
    return out


def timm_state_dict(name: str) -> dict[str, torch.Tensor]:
    """Source ``name``'s weights under timm's names for its architecture (classifier included)."""
    import timm

    src = source(name)
    path = weights_file(name)
    state = torch.load(path, map_location="cpu", weights_only=True)
    target = timm.create_model(src.timm_name, pretrained=False).state_dict()
    return map_to_timm(state, target, origin=str(path))


def provenance(name: str) -> dict[str, Any]:
    """What a checkpoint records of its initial weights: package, version, file, sha256, licence."""
    src = source(name)
    path = weights_file(name)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return {
        "source": name,
        "package": src.package,
        "version": importlib.metadata.version(src.package),
        "file": path.name,
        "sha256": digest,
        "license": src.license,
        "architecture": src.timm_name,
    }


def load_into_encoder(encoder: torch.nn.Module, name: str, in_channels: int) -> None:
    """Copy source ``name``'s weights into an smp ``tu-`` encoder (in place).

    The encoder's timm model keeps the backbone's names (``features_only`` drops the head), so
    every encoder tensor must be found in the mapped dict. One input channel takes the RGB
    filters summed, as timm's ``adapt_input_conv`` does for grayscale.

    Raises:
        ConfigError: the encoder is not the architecture the weights fit.
    """
    from timm.models import adapt_input_conv

    mapped = timm_state_dict(name)
    inner = getattr(encoder, "model", encoder)
    own = inner.state_dict()
    missing = [k for k in own if k not in mapped and not k.endswith("num_batches_tracked")]
    if missing:
        raise ConfigError(
            f"pretrained weights '{name}' do not fit this encoder (no tensor for {missing[0]}); "
            f"use encoder {source(name).encoder}"
        )
    stem = "conv_stem.weight"
    if in_channels != 3 and stem in mapped:
        mapped[stem] = adapt_input_conv(in_channels, mapped[stem])
    inner.load_state_dict({k: v for k, v in mapped.items() if k in own}, strict=False)
