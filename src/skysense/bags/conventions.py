"""The recording's axis conventions, mapped onto DESIGN.md's (NED world, FRD body).

ROS drivers differ: REP 103 says ENU world and FLU body, PX4 and many INS say NED and FRD.
A recording's attitude ``R_wb`` (body vectors into its world frame) becomes DESIGN.md's
``R_nb = W · R_wb · B`` with ``W`` its world axes in NED and ``B`` FRD axes in its body
frame; both are signed permutations, so the mapping is exact and its own inverse up to a
transpose. Gimbal angles are taken in the body convention too: in FLU, pan and tilt turn the
other way (``B · Rz(a) · B = Rz(-a)``, ``B · Ry(a) · B = Ry(-a)``, roll keeps its sign).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated

import numpy as np
from scipy.spatial.transform import Rotation

from skysense.core.checks import Label, OneOf, checked

WORLDS = ("ned", "enu")
BODIES = ("frd", "flu")

#: ENU vectors to NED: (e, n, u) -> (n, e, -u).
_NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
#: FRD vectors to FLU and back (the same matrix).
_FLU_FROM_FRD = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
@checked()
class Conventions:
    """How a recording states its attitudes, local positions and gimbal angles.

    Attributes:
        world: ``"ned"`` (DESIGN.md) or ``"enu"`` (ROS REP 103): the frame of attitudes and
            of local pose positions.
        body: ``"frd"`` (DESIGN.md) or ``"flu"`` (REP 103): the body (and gimbal) axes.
    """

    world: Annotated[str, OneOf(*WORLDS), Label("world frame")] = "ned"
    body: Annotated[str, OneOf(*BODIES), Label("body frame")] = "frd"

    @property
    def W(self) -> np.ndarray:
        """(3, 3): the recording's world vectors into NED."""
        return _NED_FROM_ENU if self.world == "enu" else np.eye(3)

    @property
    def B(self) -> np.ndarray:
        """(3, 3): FRD vectors into the recording's body axes (symmetric, its own inverse)."""
        return _FLU_FROM_FRD if self.body == "flu" else np.eye(3)

    def r_nb(self, r_wb: np.ndarray) -> np.ndarray:
        """Recording attitudes (..., 3, 3) into DESIGN.md's ``R_nb`` (..., 3, 3)."""
        return self.W @ np.asarray(r_wb, float) @ self.B

    def r_wb(self, r_nb: np.ndarray) -> np.ndarray:
        """DESIGN.md's ``R_nb`` (..., 3, 3) into the recording's attitudes (..., 3, 3)."""
        return self.W.T @ np.asarray(r_nb, float) @ self.B

    def to_ned(self, xyz: np.ndarray) -> np.ndarray:
        """Local positions (..., 3) in the recording's world axes into NED (..., 3)."""
        return np.asarray(xyz, float) @ self.W.T

    def from_ned(self, ned: np.ndarray) -> np.ndarray:
        """NED positions (..., 3) into the recording's world axes (..., 3)."""
        return np.asarray(ned, float) @ self.W

    def gimbal(self, pan: np.ndarray, tilt: np.ndarray, roll: np.ndarray) -> tuple:
        """Gimbal angles between the recording's and DESIGN.md's body axes (either way)."""
        sign = -1.0 if self.body == "flu" else 1.0
        return sign * np.asarray(pan, float), sign * np.asarray(tilt, float), np.asarray(roll)

    def label(self) -> str:
        """``"ned/frd"``: how the conventions are written into a bag's metadata."""
        return f"{self.world}/{self.body}"

    @classmethod
    def parse(cls, text: str) -> Conventions:
        """The inverse of ``label``."""
        world, _, body = str(text).partition("/")
        return cls(world.strip().lower(), body.strip().lower() or "frd")


def euler_zyx_deg(r: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roll, pitch, yaw (deg, each (N,)) of rotations (N, 3, 3) = ``Rz(yaw) Ry(pitch) Rx(roll)``.

    The same decomposition serves the gimbal (``R_bg = Rz(pan) Ry(tilt) Rx(roll)``). Yaw and
    roll come back in (-180, 180], pitch in [-90, 90].
    """
    yaw, pitch, roll = Rotation.from_matrix(np.asarray(r, float)).as_euler("ZYX", degrees=True).T
    return roll, pitch, yaw


def quaternions(r: np.ndarray) -> np.ndarray:
    """ROS quaternions (N, 4) as x, y, z, w of rotations (N, 3, 3)."""
    return Rotation.from_matrix(np.asarray(r, float)).as_quat()


def matrices(q_xyzw: np.ndarray) -> np.ndarray:
    """Rotations (N, 3, 3) of ROS quaternions (N, 4) as x, y, z, w (normalised here)."""
    return Rotation.from_quat(np.asarray(q_xyzw, float)).as_matrix()
