"""Which topic gives which navigation quantity, and how to read it from a message.

Three roles make a pose: ``position`` (lat/lon/alt, or x/y/z in a local frame at the clip's
origin), ``attitude`` (a quaternion, or roll/pitch/yaw) and ``gimbal`` (pan/tilt/roll, or
three joints of a JointState). Standard message types know their fields (``DEFAULT_FIELDS``);
a mapping file gives the fields of any other type, by dotted path, so one code path reads both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from skysense.bags import messages as m

ROLES = ("position", "attitude", "gimbal")

#: the standard types per role and the fields they are read from
DEFAULT_FIELDS: dict[tuple[str, str], dict[str, str]] = {
    ("position", m.NAVSATFIX): {"lat": "latitude", "lon": "longitude", "alt": "altitude"},
    ("position", m.POSE): {"x": "pose.position.x", "y": "pose.position.y", "z": "pose.position.z"},
    **{
        ("position", t): {
            "x": "pose.pose.position.x",
            "y": "pose.pose.position.y",
            "z": "pose.pose.position.z",
        }
        for t in (m.POSE_COV, m.ODOMETRY)
    },
    ("attitude", m.IMU): {"quaternion": "orientation"},
    ("attitude", m.QUATERNION): {"quaternion": "quaternion"},
    ("attitude", m.POSE): {"quaternion": "pose.orientation"},
    ("attitude", m.POSE_COV): {"quaternion": "pose.pose.orientation"},
    ("attitude", m.ODOMETRY): {"quaternion": "pose.pose.orientation"},
    ("gimbal", m.VECTOR3): {"roll": "vector.x", "tilt": "vector.y", "pan": "vector.z"},
    ("gimbal", m.JOINT_STATE): {},
}

#: the field sets a role may be given (one of them, complete)
FIELD_SETS: dict[str, tuple[tuple[str, ...], ...]] = {
    "position": (("lat", "lon", "alt"), ("x", "y", "z")),
    "attitude": (("quaternion",), ("roll", "pitch", "yaw")),
    "gimbal": (("pan", "tilt", "roll"), ("joints",)),
}


@dataclass(frozen=True)
class RoleSpec:
    """Where one role's samples come from.

    Attributes:
        role: ``position``, ``attitude`` or ``gimbal``.
        topic: the topic.
        fields: quantity -> dotted field path (empty: the type's ``DEFAULT_FIELDS``).
        joints: for a JointState: the joint names of pan, tilt and roll.
        unit: ``rad`` or ``deg`` for Euler and gimbal angles.
        stamp: ``header`` (header.stamp; the bag's time for types without one), ``log``
            (the bag's receive time) or a dotted path to a builtin_interfaces/Time.
        source: how the user chose it, for messages (``--fix-topic``, ``mapping.yaml``).
    """

    role: str
    topic: str
    fields: dict[str, str] = field(default_factory=dict)
    joints: tuple[str, str, str] = ("pan", "tilt", "roll")
    unit: str = "rad"
    stamp: str = "header"
    source: str = ""

    def resolved(self, msgtype: str) -> RoleSpec | None:
        """This spec with the type's default fields filled in; None if the type has none."""
        if self.fields or (self.role == "gimbal" and msgtype == m.JOINT_STATE):
            return self
        defaults = DEFAULT_FIELDS.get((self.role, msgtype))
        if defaults is None:
            return None
        return RoleSpec(
            self.role, self.topic, dict(defaults), self.joints, self.unit, self.stamp, self.source
        )

    @property
    def local(self) -> bool:
        """Whether positions are x/y/z in a local frame (they need the clip's origin)."""
        return self.role == "position" and "x" in self.fields


def types_for(role: str) -> list[str]:
    """The standard types a role can read, for messages."""
    return sorted({t for (r, t) in DEFAULT_FIELDS if r == role})


def sample_stamp(spec: RoleSpec, msg: object, log_ns: int) -> int:
    """The stamp (ns) a sample counts at, as ``spec.stamp`` says."""
    if spec.stamp == "log":
        return int(log_ns)
    if spec.stamp == "header":
        s = m.stamp_of(msg)
        return int(log_ns) if s is None else s
    t = m.field(msg, spec.stamp)
    return int(t.sec) * m.NS + int(t.nanosec)


def _num(msg: object, path: str) -> float:
    v = m.field(msg, path)
    try:
        return float(v)
    except (TypeError, ValueError):
        raise m.MessageError(f"field '{path}' is not a number ({type(v).__name__})") from None


def read_sample(spec: RoleSpec, msg: object, msgtype: str) -> np.ndarray | None:
    """One sample of ``spec.role`` from ``msg``, or None where the message says it has none.

    Returns:
        position: (3,) lat, lon, alt (deg, deg, m) or x, y, z (m); attitude: (4,) quaternion
        x, y, z, w in the recording's axes; gimbal: (3,) pan, tilt, roll in rad, the
        recording's axes.

    Raises:
        MessageError: a field missing or not a number, a joint not in the JointState.
    """
    f = spec.fields
    if spec.role == "position":
        if msgtype == m.NAVSATFIX and int(msg.status.status) < 0:
            return None  # STATUS_NO_FIX: the receiver says this fix is not one
        keys = ("lat", "lon", "alt") if "lat" in f else ("x", "y", "z")
        v = np.array([_num(msg, f[k]) for k in keys])
    elif spec.role == "attitude":
        if msgtype == m.IMU and float(msg.orientation_covariance[0]) == -1.0:
            return None  # REP 145: no orientation estimate in this message
        if "quaternion" in f:
            q = m.field(msg, f["quaternion"])
            v = np.array([float(q.x), float(q.y), float(q.z), float(q.w)])
            n = float(np.linalg.norm(v))
            if not (math.isfinite(n) and n > 1e-6):
                return None
            v = v / n
        else:
            ang = [_num(msg, f[k]) for k in ("yaw", "pitch", "roll")]
            if not np.all(np.isfinite(ang)):
                return None
            v = Rotation.from_euler("ZYX", ang, degrees=spec.unit == "deg").as_quat()
    else:
        if msgtype == m.JOINT_STATE and not f:
            v = _joints(msg, spec.joints)
        else:
            v = np.array([_num(msg, f[k]) for k in ("pan", "tilt", "roll")])
        if spec.unit == "deg":
            v = np.radians(v)
    return v if np.all(np.isfinite(v)) else None


def _joints(msg: object, names: tuple[str, str, str]) -> np.ndarray:
    have = list(msg.name)
    pos = np.asarray(msg.position, float)
    missing = [n for n in names if n not in have]
    if missing:
        raise m.MessageError(f"joint(s) {missing} not in the JointState (it has {have})")
    idx = [have.index(n) for n in names]
    if max(idx) >= len(pos):
        raise m.MessageError(f"JointState has {len(have)} names but {len(pos)} positions")
    return pos[idx]
