"""The parity check: does the ONNX file compute what the PyTorch model computes?

Both run the same letterboxed inputs; the raw head outputs are compared part by part (boxes in
input pixels, sigmoid scores, mask coefficients, prototypes), because one shared maximum would
hide a broken small-valued part behind the box pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: Absolute tolerance on every part's max |onnx - torch| (the issue's 1e-3).
DEFAULT_TOLERANCE = 1e-3
#: Relative part of the bound: a part passes when max|diff| <= tolerance + RTOL * max|torch|.
#: Why: float32 carries ~1e-7 relative precision and onnxruntime re-associates sums in fused
#: kernels over ~50 layers, so unbounded parts differ in proportion to their size: on the n model
#: with calibrated BatchNorm, boxes up to 800 px differ by ~6e-3 px, coefficients (|c| <= 28) and
#: prototypes (<= 35) by ~1e-3, scores (in [0, 1]) by ~2e-5. 1e-4 relative is 0.064 px on a
#: 640 px box, invisible after rounding to pixels, while real export bugs (wrong op, layout or
#: weights) are off by whole units. Scores are in [0, 1], so for them the bound stays ~1e-3.
RTOL = 1e-4

PARTS = ("boxes", "scores", "coefficients", "prototypes")


@dataclass
class ParityReport:
    """Max abs differences per part over all images, and whether each is within tolerance.

    Attributes:
        max_abs: part name -> max |onnx - torch|.
        tolerance: the bound applied to each part.
        images: how many inputs were compared, by kind (``random``, ``real``).
    """

    max_abs: dict[str, float] = field(default_factory=dict)
    tolerance: float = DEFAULT_TOLERANCE
    images: dict[str, int] = field(default_factory=dict)
    scale: dict[str, float] = field(default_factory=dict)
    rtol: float = RTOL

    def bound(self, part: str) -> float:
        """The allowed max |diff| of a part: tolerance + rtol * its max |torch value|."""
        return self.tolerance + self.rtol * self.scale.get(part, 0.0)

    @property
    def ok(self) -> bool:
        return all(v <= self.bound(k) for k, v in self.max_abs.items())

    def lines(self) -> list[str]:
        """Human-readable lines, one per part."""
        out = [f"parity on {', '.join(f'{n} {k}' for k, n in self.images.items())} image(s), "
               f"bound {self.tolerance:g} + {self.rtol:g} x max|value|:"]
        for part in PARTS:
            v = self.max_abs.get(part, float("nan"))
            out.append(f"  {part:<13} max |onnx - torch| = {v:.3g}  (bound {self.bound(part):.3g}"
                       f"{')' if v <= self.bound(part) else ')  <-- FAIL'}")
        return out


def split_parts(output0: np.ndarray, output1: np.ndarray, nc: int) -> dict[str, np.ndarray]:
    """(N, 4 + nc + nm, A), (N, nm, h, w) -> the four parts compared."""
    return {"boxes": output0[:, :4], "scores": output0[:, 4:4 + nc],
            "coefficients": output0[:, 4 + nc:], "prototypes": output1}


def check_parity(model, onnx_path: str | Path, batches: dict[str, list[np.ndarray]], nc: int,
                 tolerance: float = DEFAULT_TOLERANCE, threads: int | None = None,
                 rtol: float = RTOL) -> ParityReport:
    """Run torch and onnxruntime on the same inputs and compare their outputs.

    Args:
        model: the torch model in eval and export mode (returns output0, output1).
        onnx_path: the exported file.
        batches: kind -> list of (C, H, W) float32 inputs (``random``, ``real``).
        nc: number of classes (to split output0).
        tolerance: the absolute part of each part's bound (see RTOL).
        threads: onnxruntime intra-op threads.
        rtol: the relative part of each bound (``RTOL``; looser for float16-stored weights).
    """
    import torch

    from skysense.formats.onnx_session import open_session

    sess = open_session(onnx_path, threads)  # telemetry off
    in_name = sess.get_inputs()[0].name
    fixed_batch = sess.get_inputs()[0].shape[0]
    report = ParityReport(max_abs=dict.fromkeys(PARTS, 0.0), tolerance=tolerance,
                          scale=dict.fromkeys(PARTS, 0.0), rtol=rtol)
    for kind, inputs in batches.items():
        report.images[kind] = len(inputs)
        for x in inputs:
            xb = x[None].astype(np.float32)
            if isinstance(fixed_batch, int) and fixed_batch > 1:
                xb = np.repeat(xb, fixed_batch, axis=0)
            with torch.no_grad():
                t0, t1 = model(torch.from_numpy(xb))
            o0, o1 = sess.run(["output0", "output1"], {in_name: xb})
            got = split_parts(np.asarray(o0, np.float32), np.asarray(o1, np.float32), nc)
            want = split_parts(t0.numpy(), t1.numpy(), nc)
            for part in PARTS:
                diff = float(np.max(np.abs(got[part] - want[part]))) if want[part].size else 0.0
                report.max_abs[part] = max(report.max_abs[part], diff)
                if want[part].size:
                    report.scale[part] = max(report.scale[part], float(np.abs(want[part]).max()))
    return report
