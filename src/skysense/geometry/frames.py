"""Rotations between the NED, body (FRD), gimbal and camera (OpenCV) frames.

The conventions are DESIGN.md's ("Conventions"): ``R_nb = Rz(yaw) Ry(pitch) Rx(roll)`` maps
body vectors to NED; ``R_bg = Rz(pan) Ry(tilt) Rx(gimbal_roll)`` maps gimbal vectors to body;
``R_GC`` maps camera vectors (x right, y down, z forward) into the gimbal frame (x forward,
y right, z down). Angles in degrees at the API, radians inside.

Note on signs: with ``Ry`` as written, a positive pitch turns the body x axis towards -z
(up in NED), so positive pitch is nose up; the same holds for gimbal tilt.
"""

from __future__ import annotations

import numpy as np

#: Camera axes expressed in the gimbal frame: camera z (optical axis) -> gimbal x (forward),
#: camera x (right) -> gimbal y (right), camera y (down) -> gimbal z (down).
R_GC = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def rot_x(a_rad: float) -> np.ndarray:
    """Rotation about x by ``a_rad`` (DESIGN.md's ``Rx``)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a_rad: float) -> np.ndarray:
    """Rotation about y by ``a_rad`` (DESIGN.md's ``Ry``)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a_rad: float) -> np.ndarray:
    """Rotation about z by ``a_rad`` (DESIGN.md's ``Rz``)."""
    c, s = np.cos(a_rad), np.sin(a_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def body_to_ned(roll_deg: float, pitch_deg: float, yaw_deg: float) -> np.ndarray:
    """``R_nb``: body (FRD) vectors to NED, from the aircraft's attitude in degrees."""
    return rot_z(np.radians(yaw_deg)) @ rot_y(np.radians(pitch_deg)) @ rot_x(np.radians(roll_deg))


def gimbal_to_body(pan_deg: float, tilt_deg: float, gimbal_roll_deg: float) -> np.ndarray:
    """``R_bg``: gimbal vectors to body; positive pan looks right, positive tilt looks up."""
    return (
        rot_z(np.radians(pan_deg))
        @ rot_y(np.radians(tilt_deg))
        @ rot_x(np.radians(gimbal_roll_deg))
    )


def camera_to_ned(
    roll_deg: float,
    pitch_deg: float,
    yaw_deg: float,
    pan_deg: float = 0.0,
    tilt_deg: float = 0.0,
    gimbal_roll_deg: float = 0.0,
) -> np.ndarray:
    """``R_nc = R_nb · R_bg · R_GC``: camera (OpenCV) vectors to NED."""
    return (
        body_to_ned(roll_deg, pitch_deg, yaw_deg)
        @ gimbal_to_body(pan_deg, tilt_deg, gimbal_roll_deg)
        @ R_GC
    )


def line_of_sight_angles(r_nc: np.ndarray) -> tuple[float, float]:
    """Azimuth (deg, clockwise from north) and elevation (deg, up positive) of the optical axis."""
    axis = r_nc[:, 2]
    azimuth = float(np.degrees(np.arctan2(axis[1], axis[0])))
    elevation = float(np.degrees(np.arcsin(np.clip(-axis[2], -1.0, 1.0))))
    return azimuth, elevation
