"""The report's frames: a picture of the pipeline's state on a sample frame, from views.npz.

The report's "frames" show the steps the grids come from (the paper's figure 3b): the cloud
mask's outline, each feature track's path over its last views, and this iteration's
triangulated points projected back into the frame. The run keeps only the data
(``formats.run.FrameView`` in RUN/views.npz); this module draws it into RUN/views/NN_label.jpg,
with OpenCV only (its built-in Hershey font; nothing to load).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from skysense.core.files import write_bytes_atomic
from skysense.formats.run import VIEWS_DIR, VIEWS_FILE, FrameView, read_views_npz

MASK_BGR = (255, 200, 0)  # cyan-blue outline and tint
TRACK_BGR = (0, 220, 255)  # yellow paths
FEATURE_BGR = (0, 200, 0)  # green: where each tracked feature is now
POINT_BGR = (0, 0, 255)  # red: triangulated this iteration
TRAIL_VIEWS = 6  # views of a track's path drawn
MAX_POINTS = 300  # new points drawn at most (evenly thinned), so the cloud stays visible
JPEG_QUALITY = 85  # of the pictures in views/


def draw_frame_view(
    image: np.ndarray,
    mask: np.ndarray | None,
    tracks: Sequence[np.ndarray],
    points_px: np.ndarray,
    caption: str = "",
    max_side: int = 960,
) -> np.ndarray:
    """The frame (BGR uint8) with the mask outline, track paths and new points.

    Args:
        image: the sample frame, gray or BGR.
        mask: the HxW bool cloud mask the pipeline used (None: not drawn).
        tracks: per live track its (V, N, 2) pixel path (the last view is this frame).
        points_px: (M, 2) pixels of the points triangulated at this frame (in the image).
        caption: a line written in the top-left corner.
        max_side: the result is shrunk so its longer side is at most this.
    """
    view = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    view = np.ascontiguousarray(view[..., :3]).copy()
    if mask is not None and mask.any():
        m = mask.astype(np.uint8)
        tint = view.copy()
        tint[mask] = MASK_BGR
        view = cv2.addWeighted(view, 0.8, tint, 0.2, 0)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(view, contours, -1, MASK_BGR, 2, cv2.LINE_AA)
    for obs in tracks:
        path = obs[-TRAIL_VIEWS:]  # (V, N, 2)
        if path.shape[0] >= 2:
            # one (V, 2) int32 polyline per feature, each contiguous as OpenCV wants it
            lines = np.ascontiguousarray(np.transpose(path, (1, 0, 2)).round().astype(np.int32))
            cv2.polylines(view, list(lines), False, TRACK_BGR, 1, cv2.LINE_AA)
        if path.shape[0]:
            for x, y in path[-1].round().astype(int):
                cv2.circle(view, (int(x), int(y)), 2, FEATURE_BGR, -1, cv2.LINE_AA)
    px = np.asarray(points_px, float).reshape(-1, 2)
    px = px[:: max(1, -(-len(px) // MAX_POINTS))]
    for x, y in px.round().astype(int):
        cv2.drawMarker(view, (int(x), int(y)), POINT_BGR, cv2.MARKER_CROSS, 5, 1)
    scale = min(1.0, max_side / max(view.shape[:2]))
    if scale < 1.0:
        view = cv2.resize(view, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    if caption:
        for colour, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):
            cv2.putText(
                view, caption, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.55, colour, width, cv2.LINE_AA
            )
    return view


def draw_view(view: FrameView) -> np.ndarray:
    """The picture of one ``FrameView`` (BGR uint8)."""
    return draw_frame_view(view.image(), view.mask, view.tracks, view.points_px, view.caption)


def view_file_name(k: int, label: str) -> str:
    """``NN_label.jpg``: the k-th view, its label made safe for a file name."""
    slug = "".join(ch if ch.isalnum() or ch in ".-" else "_" for ch in label).strip("_")
    return f"{k:02d}_{slug}.jpg"


def write_frame_views(run_dir: str | Path) -> list[Path]:
    """Draw RUN/views/NN_label.jpg from RUN/views.npz; returns the pictures in order.

    The folder's earlier pictures are replaced. A run from before views.npz keeps the
    pictures it has.

    Raises:
        DataError: views.npz is malformed.
    """
    run_dir = Path(run_dir)
    folder = run_dir / VIEWS_DIR
    if not (run_dir / VIEWS_FILE).is_file():
        return sorted(folder.glob("*.jpg"))
    views = read_views_npz(run_dir / VIEWS_FILE)
    for old in folder.glob("*.jpg"):
        old.unlink()
    paths = []
    for k, view in enumerate(views):
        ok, data = cv2.imencode(".jpg", draw_view(view), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
        if ok:
            folder.mkdir(exist_ok=True)
            paths.append(folder / view_file_name(k, view.label))
            write_bytes_atomic(paths[-1], data.tobytes())
    return paths
