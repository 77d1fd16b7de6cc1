"""Mixed precision for training: bfloat16 autocast where the hardware computes it natively.

bfloat16 has float32's exponent range, so unlike float16 it needs no loss scaling; the weights,
the optimiser state and the loss stay float32 (the head's outputs are cast back before the
loss). On CPUs with AVX512-BF16/AMX (oneDNN reports them) convolutions run in bfloat16:
measured on this project's 2-core Xeon with the n model at 320 px, the forward pass takes
0.54x the float32 time and a whole training step 0.86x. Elsewhere bfloat16 would be emulated and
slower, so ``amp: auto`` turns it on only where it is native.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from typing import Any

import torch


def bf16_native(device: torch.device) -> bool:
    """Whether ``device`` computes bfloat16 convolutions natively."""
    if device.type == "cuda":
        return bool(torch.cuda.is_bf16_supported())
    if device.type == "cpu":
        return bool(torch.backends.mkldnn.is_available()) and bool(
            torch.ops.mkldnn._is_mkldnn_bf16_supported()
        )
    return False


def use_amp(setting: str, device: torch.device) -> bool:
    """Resolve a recipe's ``amp`` ("auto", "bf16" or "off") for a device."""
    if setting == "off":
        return False
    if setting == "bf16":
        return True
    return bf16_native(device)


def autocast(enabled: bool, device: torch.device) -> AbstractContextManager[Any]:
    """bfloat16 autocast on ``device`` when enabled, else nothing."""
    if not enabled:
        return nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def to_float32(raw: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The head's raw outputs with floating tensors cast back to float32 for the loss."""
    return {k: v.float() if v.is_floating_point() else v for k, v in raw.items()}
