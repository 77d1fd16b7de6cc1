"""``skysense segment``: cloud masks and contour overlays for images, with an ONNX model."""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import COUNT, FRACTION, IOU, THREADS

#: Contour colour of the paper's figures (orange), BGR.
ORANGE_BGR = (0, 165, 255)
DETECTIONS = "detections.csv"  #: every segment output has it


def _write_png(path: Path, image) -> None:
    import cv2

    from skysense.core.files import write_bytes_atomic

    ok, buf = cv2.imencode(".png", image)
    if not ok:  # pragma: no cover - cv2 encodes any uint8 image as PNG
        raise OSError(f"cannot encode {path}")
    write_bytes_atomic(path, buf.tobytes())


def overlay(image, cloud_mask, thickness: int = 2):
    """The image (as BGR) with the outlines of the cloud mask drawn in orange."""
    import cv2
    import numpy as np

    bgr = cv2.cvtColor(image, cv2.COLOR_GRAY2BGR) if image.ndim == 2 else image[..., :3].copy()
    contours, _ = cv2.findContours(cloud_mask.astype(np.uint8), cv2.RETR_LIST,
                                   cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(bgr, contours, -1, ORANGE_BGR, thickness, lineType=cv2.LINE_AA)
    return bgr


def _unique_stems(paths: list[Path]) -> list[str]:
    seen: dict[str, int] = {}
    out = []
    for p in paths:
        n = seen.get(p.stem, 0)
        seen[p.stem] = n + 1
        out.append(p.stem if n == 0 else f"{p.stem}_{n}")
    return out


@click.command("segment")
@click.option("--model", "model_path", required=True, type=click.Path(dir_okay=False),
              help="YOLOv8-seg ONNX file (skysense export or Ultralytics export).")
@click.argument("images", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False),
              help="Output folder: masks/, overlays/ and detections.csv (new, empty, or an "
                   "earlier segment output, replaced whole at the end).")
@click.option("--conf", type=FRACTION, default=None,
              help="Confidence threshold (default: the model's own, metadata 'conf'; 0.25 for "
                   "a model without one).")
@click.option("--iou", type=IOU, default=0.7, show_default=True, help="NMS IoU threshold.")
@click.option("--max-det", type=COUNT, default=300, show_default=True,
              help="Instances per image at most.")
@click.option("--threads", default=None, type=THREADS, help="onnxruntime threads (default: all).")
def segment(model_path: str, images: tuple[str, ...], out_dir: str, conf: float | None,
            iou: float, max_det: int, threads: int | None) -> None:
    """Segment clouds in IMAGES with an ONNX model.

    Writes, per image, OUT/masks/NAME.png (the cloud mask: 255 = cloud), OUT/overlays/NAME.png
    (the image with cloud contours in orange, as in the paper's figures), and one
    OUT/detections.csv row per instance (box in image pixels, score, class, mask area).

    \b
    Examples:
      skysense segment --model runs/train/best.onnx frames/*.png --out seg-out
      skysense segment --model yolov8n-seg.onnx photo.jpg --out seg-out --conf 0.4
    """
    from skysense.core.files import staged_folder
    from skysense.inference.segmenter import Segmenter

    seg = Segmenter(model_path, conf=conf, iou=iou, max_det=max_det, threads=threads)
    paths = [Path(p) for p in images]
    out = Path(out_dir)
    with staged_folder(out, DETECTIONS, "segment output") as staged:
        n_rows, total_ms = _segment_into(staged, seg, paths)
    click.echo(f"segmented {len(paths)} image(s), {n_rows} instance(s), "
               f"{total_ms / max(len(paths), 1):.1f} ms/image, {seg.conf_note} -> {out}")


def _segment_into(out: Path, seg, paths: list[Path]) -> tuple[int, float]:
    """Write masks/, overlays/ and detections.csv into ``out`` (the staging folder)."""
    from skysense.core.files import write_text_atomic
    from skysense.core.progress import progress
    from skysense.formats.images import read_image

    (out / "masks").mkdir(parents=True, exist_ok=True)
    (out / "overlays").mkdir(parents=True, exist_ok=True)
    rows = ["image,instance,class,name,score,x1,y1,x2,y2,area_px"]
    total_ms = 0.0
    for path, stem in progress(zip(paths, _unique_stems(paths), strict=True), total=len(paths),
                               desc="segment", unit="img"):
        img = read_image(path)
        res = seg(img)
        total_ms += res.timing_ms.get("total", 0.0)
        _write_png(out / "masks" / f"{stem}.png", res.cloud_mask.astype("uint8") * 255)
        _write_png(out / "overlays" / f"{stem}.png", overlay(img, res.cloud_mask))
        for k in range(len(res)):
            c = int(res.classes[k])
            x1, y1, x2, y2 = (float(v) for v in res.boxes[k])
            rows.append(f"{path.name},{k},{c},{seg.names.get(c, c)},{res.scores[k]:.5f},"
                        f"{x1:.2f},{y1:.2f},{x2:.2f},{y2:.2f},{int(res.masks[k].sum())}")
    write_text_atomic(out / DETECTIONS, "\n".join(rows) + "\n")
    return len(rows) - 1, total_ms
