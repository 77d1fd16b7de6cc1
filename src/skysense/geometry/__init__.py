"""Frames, camera model and poses (numpy, pymap3d and OpenCV; never torch)."""

from skysense.geometry.camera import Camera
from skysense.geometry.frames import (
    R_GC,
    body_to_ned,
    camera_to_ned,
    gimbal_to_body,
    line_of_sight_angles,
    rot_x,
    rot_y,
    rot_z,
)
from skysense.geometry.geodesy import (
    GeoOrigin,
    ecef_to_geodetic,
    ecef_to_ned,
    geodetic_to_ecef,
    geodetic_to_ned,
    ned_to_ecef,
    ned_to_geodetic,
)
from skysense.geometry.pose import POSE_COLUMNS, Pose

KNOT_MS = 1852.0 / 3600.0  #: one knot in metres per second

__all__ = [
    "KNOT_MS",
    "POSE_COLUMNS",
    "R_GC",
    "Camera",
    "GeoOrigin",
    "Pose",
    "body_to_ned",
    "camera_to_ned",
    "ecef_to_geodetic",
    "ecef_to_ned",
    "geodetic_to_ecef",
    "geodetic_to_ned",
    "gimbal_to_body",
    "line_of_sight_angles",
    "ned_to_ecef",
    "ned_to_geodetic",
    "rot_x",
    "rot_y",
    "rot_z",
]
