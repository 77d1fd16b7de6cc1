"""Put this folder on PYTHONPATH to make the training extra unimportable in that process.

Used by the tests of a runtime-only install (``import torch`` must fail there, as it does
on an on-board computer that installed ``pip install skysense`` alone) and by
``.ci/runtime_only.sh``.
"""

import sys

BLOCKED = {"torch", "torchvision", "segmentation_models_pytorch", "timm", "kornia",
           "albumentations", "onnx", "onnxslim", "ultralytics"}


class _Blocker:
    """A meta path finder that refuses the blocked top-level packages."""

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked for a runtime-only "
                                      "test)", name=name)
        return None


sys.meta_path.insert(0, _Blocker())
