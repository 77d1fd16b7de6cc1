"""A picture of the pipeline's state on one sample frame: what it segmented, tracked, triangulated.

The report's "frames" show the steps the grids come from (the paper's figure 3b): the cloud
mask's outline, each feature track's path over its last views, and this iteration's
triangulated points projected back into the frame. Drawn with OpenCV only (its built-in
Hershey font; nothing to load), so a live display on the aircraft can use the same function.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from skysense.geometry.camera import Camera
from skysense.geometry.pose import Pose
from skysense.inference.tracks import Track

MASK_BGR = (255, 200, 0)  # cyan-blue outline and tint
TRACK_BGR = (0, 220, 255)  # yellow paths
FEATURE_BGR = (0, 200, 0)  # green: where each tracked feature is now
POINT_BGR = (0, 0, 255)  # red: triangulated this iteration
TRAIL_VIEWS = 6  # views of a track's path drawn
MAX_POINTS = 300  # new points drawn at most (evenly thinned), so the cloud stays visible


def draw_frame_view(
    image: np.ndarray,
    mask: np.ndarray | None,
    tracks: Sequence[Track],
    points_ned: np.ndarray,
    pose: Pose,
    camera: Camera,
    caption: str = "",
    max_side: int = 960,
) -> np.ndarray:
    """The frame (BGR uint8) with the mask outline, track paths and projected new points.

    Args:
        image: the sample frame, gray or BGR.
        mask: the HxW bool cloud mask the pipeline used (None: not drawn).
        tracks: the pipeline's live tracks (their last view is this frame).
        points_ned: (N, 3) points triangulated at this frame, NED metres.
        pose: this frame's camera pose; camera: its intrinsics.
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
    for tr in tracks:
        path = tr.obs[-TRAIL_VIEWS:]  # (V, N, 2)
        if path.shape[0] >= 2:
            lines = np.transpose(path, (1, 0, 2)).round().astype(np.int32)
            cv2.polylines(view, list(lines), False, TRACK_BGR, 1, cv2.LINE_AA)
        for x, y in tr.last.round().astype(int):
            cv2.circle(view, (int(x), int(y)), 2, FEATURE_BGR, -1, cv2.LINE_AA)
    if len(points_ned):
        px, front = pose.project(camera, np.asarray(points_ned, float))
        px = px[front & camera.in_image(px)]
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
