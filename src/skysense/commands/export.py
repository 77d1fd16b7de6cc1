"""``skysense export``: a training checkpoint -> ONNX, with the parity check."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import COUNT, IMGSZ, POSITIVE, OptionInt


@click.command("export")
@click.option("--weights", required=True, type=click.Path(dir_okay=False),
              help="skysense checkpoint (.pt), e.g. runs/train/best.pt.")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="ONNX file to write (replaced only when the parity check passes).")
@click.option("--imgsz", type=IMGSZ, default=None,
              help="Square input size, a multiple of 32 (default: the training size).")
@click.option("--opset", type=COUNT, default=17, show_default=True, help="ONNX opset.")
@click.option("--dynamic", is_flag=True, help="Dynamic batch, height and width.")
@click.option("--simplify", is_flag=True, help="Simplify the graph with onnxslim.")
@click.option("--half-weights", is_flag=True,
              help="Store the weights as float16: half the file, float32 compute "
                   "(onnxruntime folds the casts at load).")
@click.option("--batch", type=COUNT, default=1, show_default=True, help="Static batch size.")
@click.option("--parity-image", "parity_images", multiple=True, type=click.Path(dir_okay=False),
              help="Image for the parity check (repeatable; default: the training data's "
                   "val images, else toy images).")
@click.option("--tolerance", type=POSITIVE, default=1e-3, show_default=True,
              help="Absolute part of the parity bound (plus 1e-4 x the largest value).")
@click.option("--conf", type=float, default=None,  # checked by check_conf: (0, 1)
              help="Operating threshold to write as metadata 'conf' (default: the checkpoint's "
                   "validation confidence of maximum mask F1).")
@click.option("--int8", "int8_data", type=click.Path(), default=None,
              help="Also quantise to int8 (onnxruntime QDQ, convolutions only), calibrated on "
                   "this dataset's train images and checked on its val images (the first "
                   "of: every convolution, all but the input block's, all but the input "
                   "block's and the head's, whose masks match float to pixel IoU 0.9); --out "
                   "is then the int8 file.")
@click.option("--int8-images", type=OptionInt(4), default=64, show_default=True,
              help="Calibration (and check) images for --int8.")
def export(weights: str, out_path: str, imgsz: int | None, opset: int, dynamic: bool,
           simplify: bool, half_weights: bool, batch: int, parity_images: tuple[str, ...],
           tolerance: float, conf: float | None, int8_data: str | None,
           int8_images: int) -> None:
    """Export a checkpoint to ONNX (YOLOv8-seg layout) and check it against PyTorch.

    The ONNX file has input 'images' and outputs 'output0' / 'output1' as Ultralytics
    names them, and metadata props as Ultralytics writes them plus skysense's (channels,
    training config, metrics, and 'conf': the operating threshold the runtime uses unless
    told another), so ``skysense segment``, ``skysense eval`` and Ultralytics tools read it.
    The export fails (exit 1, the old file kept) if onnxruntime and PyTorch differ by more
    than --tolerance.

    \b
    Examples:
      skysense export --weights runs/train/best.pt --out cloud-n.onnx
      skysense export --weights best.pt --out cloud.onnx --imgsz 640 --dynamic --simplify
      skysense export --weights best.pt --out cloud-small.onnx --half-weights
      skysense export --weights best.pt --out cloud.onnx --conf 0.3
      skysense export --weights best.pt --out cloud-int8.onnx --int8 synth
    """
    from skysense.core.optional import require

    require("torch", "ONNX export")  # one line naming the extra, not a traceback
    from skysense.export.onnx_export import export_onnx

    if int8_data is not None and (dynamic or half_weights):
        raise click.UsageError("--int8 needs a static float32 export: no --dynamic/--half-weights")
    final = Path(out_path)
    if int8_data is not None:  # the float export is the int8 file's reference, kept aside
        out_path = str(final.with_name(f".{final.stem}.float.onnx"))
    res = export_onnx(weights, out_path, imgsz=imgsz, opset=opset, dynamic=dynamic,
                      simplify=simplify, batch=batch, half_weights=half_weights,
                      real_images=[Path(p) for p in parity_images] or None, tolerance=tolerance,
                      conf=conf)
    for line in res.parity.lines():
        click.echo(line)
    click.echo(_conf_line(res.conf, res.conf_source, weights))
    h, w = res.imgsz
    if int8_data is not None:
        _int8(res.path, final, int8_data, int8_images)
        return
    click.echo(f"wrote {res.path} ({h}x{w}, opset {opset}{', dynamic' if dynamic else ''}): "
               "parity passed")


def _int8(float_path: Path, out: Path, data: str, n: int) -> None:
    from skysense.export.quantize import dataset_images, quantize_int8

    try:
        q = quantize_int8(float_path, out, dataset_images(data, "train", n),
                          check_images=dataset_images(data, "val", n))
    finally:
        float_path.unlink(missing_ok=True)
    click.echo(f"wrote {q.path} (int8 {q.scope}, {q.bytes / 1e6:.1f} MB, calibrated on "
               f"{q.calib_images} images): cloud masks match the float model's to pixel IoU "
               f"{q.mask_iou:.3f}")


def _conf_line(conf: float | None, source: str, weights: str) -> str:
    """Say which operating threshold the file carries, or why it carries none."""
    if conf is None:
        return (f"conf: none written ({weights} has no validation conf_at_max_f1); the runtime "
                "will use 0.25 unless given --conf")
    origin = "given" if source == "argument" else "the validation confidence of maximum mask F1"
    return f"conf: {conf:.4g} ({origin})"
