"""Which topics an import reads, checked against the bag before a single message is read.

Each role's topic comes from, in this order: the command's option, the mapping file, the
topics a skysense export recorded in the bag, the usual names (``DEFAULT_TOPICS``). A topic
that is absent, empty or of a type the role cannot read is a problem naming the topic, where
its name came from and the option that changes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

from skysense.bags import messages as m
from skysense.bags.camera import camera_from_yaml
from skysense.bags.conventions import Conventions
from skysense.bags.mapping import Mapping
from skysense.bags.problems import ProblemLog
from skysense.bags.roles import RoleSpec, types_for
from skysense.core.checks import Gt, Interval, Label, OneOf, checked
from skysense.core.errors import ConfigError
from skysense.core.problems import Problems
from skysense.formats.clip_yaml import parse_camera, parse_origin
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin

#: the usual topic names (and what a plain ``skysense data export-bag`` writes)
DEFAULT_TOPICS = {
    "image": "/camera/image_raw",
    "camera_info": "/camera/camera_info",
    "mask": "/camera/mask",
    "position": "/ins/fix",
    "attitude": "/ins/imu",
    "gimbal": "/gimbal/joint_states",
}
OPTION = {
    "image": "--image-topic",
    "camera_info": "--camera-info-topic",
    "mask": "--mask-topic",
    "position": "--fix-topic or --pose-topic",
    "attitude": "--imu-topic or --pose-topic",
    "gimbal": "--gimbal-topic, or --fixed-gimbal PAN,TILT,ROLL for a fixed camera",
}
WHAT = {
    "image": "camera images",
    "camera_info": "camera intrinsics",
    "mask": "cloud masks",
    "position": "navigation position",
    "attitude": "navigation attitude",
    "gimbal": "gimbal angles",
}


#: a lever-arm component, m (the camera sits on the aircraft)
_LeverM = Annotated[float, Interval(ge=-100, le=100)]
#: a fixed gimbal angle, deg
_AngleDeg = Annotated[float, Interval(ge=-360, le=360)]


@dataclass(frozen=True)
@checked()
class ImportOptions:
    """What ``skysense data import-bag`` was told; None means "the bag's metadata or default".

    Angles of ``fixed_gimbal`` are degrees in DESIGN.md's conventions; ``lever_arm`` is
    metres in the FRD body frame; ``max_gap_s`` is the longest navigation silence a frame may
    be interpolated across.
    """

    image_topic: str | None = None
    camera_info_topic: str | None = None
    camera_file: Path | None = None
    mask_topic: str | None = None
    fix_topic: str | None = None
    imu_topic: str | None = None
    pose_topic: str | None = None
    gimbal_topic: str | None = None
    gimbal_joints: tuple[str, str, str] = ("pan", "tilt", "roll")
    gimbal_unit: Annotated[str, OneOf("rad", "deg"), Label("--gimbal-unit")] = "rad"
    fixed_gimbal: (
        Annotated[tuple[_AngleDeg, _AngleDeg, _AngleDeg], Label("--fixed-gimbal")] | None
    ) = None
    conventions: Conventions | None = None
    origin: GeoOrigin | None = None
    lever_arm: Annotated[tuple[_LeverM, _LeverM, _LeverM], Label("--lever-arm")] | None = None
    every: Annotated[int, Interval(ge=1, le=1_000_000), Label("--every")] = 1
    fps: Annotated[float, Interval(gt=0, le=1000), Label("--fps")] | None = None
    max_gap_s: Annotated[float, Gt(0), Label("--max-gap")] = 1.5
    stamps: Annotated[str, OneOf("header", "log"), Label("--stamps")] = "header"

    def __post_init__(self) -> None:
        if self.fps is not None and self.every != 1:
            raise ConfigError("--every and --fps exclude each other")
        if self.pose_topic is not None and (self.fix_topic or self.imu_topic):
            raise ConfigError("--pose-topic replaces --fix-topic and --imu-topic; give one")


@dataclass
class Plan:
    """The topics to read and what each is for.

    Attributes:
        image, mask, camera_info: topic names (mask and camera_info may be None).
        camera: intrinsics known before reading (``--camera`` or the bag's metadata).
        roles: ``position`` / ``attitude`` / ``gimbal`` -> the RoleSpec (types resolved).
        fixed_gimbal: pan, tilt, roll (deg, DESIGN.md) when no gimbal topic is read.
        conventions, origin, lever_arm: resolved (option, then metadata, then default).
    """

    image: str
    image_type: str
    mask: str | None
    camera_info: str | None
    camera: Camera | None
    roles: dict[str, RoleSpec]
    fixed_gimbal: tuple[float, float, float] | None
    conventions: Conventions
    origin: GeoOrigin | None
    lever_arm: tuple[float, float, float]

    def topics(self) -> set[str]:
        """Every topic this import reads."""
        names = {self.image, self.mask, self.camera_info, *(s.topic for s in self.roles.values())}
        return {n for n in names if n}


DEFAULT_NAME = "the default name"


def _pick(role: str, option: str | None, mapping: Mapping, meta: dict) -> tuple[str, str]:
    """A role's topic and where the name came from (for messages)."""
    if option:
        return option, "as given"
    if role in mapping.roles:
        return mapping.roles[role].topic, f"named in {mapping.roles[role].source}"
    recorded = (meta.get("topics") or {}).get(role)
    if recorded:
        return str(recorded), "as skysense export-bag recorded it"
    return DEFAULT_TOPICS[role], DEFAULT_NAME


def _listing(topics: dict[str, Any]) -> str:
    items = [f"{name} [{info.msgtype}]" for name, info in sorted(topics.items())]
    return (
        ", ".join(items[:12]) + (f", ... ({len(items)} in all)" if len(items) > 12 else "")
        or "none"
    )


def _check_topic(
    role: str, topic: str, source: str, topics: dict, log: ProblemLog, accepted: list[str] | None
) -> str | None:
    """The topic's type if it is usable for ``role``; otherwise a problem and None."""
    info = topics.get(topic)
    if info is None:
        log.add(
            f"topic {topic} ({WHAT[role]}, {source}) is not in the bag; choose it with "
            f"{OPTION[role]}. The bag has: {_listing(topics)}"
        )
        return None
    if accepted is not None and info.msgtype not in accepted:
        log.add(
            f"topic {topic} ({WHAT[role]}) is {info.msgtype}; expected one of "
            f"{', '.join(accepted)} (other types: --mapping FILE.yaml)"
        )
        return None
    if info.msgcount == 0:
        log.add(f"topic {topic} ({WHAT[role]}) has no messages")
        return None
    return info.msgtype


def make_plan(
    topics: dict, opts: ImportOptions, mapping: Mapping, meta: dict, log: ProblemLog
) -> Plan | None:
    """Resolve and check every topic of an import; problems go to ``log``.

    Returns:
        The plan with the roles that passed (so the rest of the bag can still be checked),
        or None when the image topic itself is unusable.
    """
    image, src = _pick("image", opts.image_topic, mapping, meta)
    image_type = _check_topic("image", image, src, topics, log, [m.IMAGE, m.COMPRESSED])
    camera, info_topic = None, None
    if opts.camera_file is not None:
        camera = camera_from_yaml(opts.camera_file)
    else:
        info_topic, src = _pick("camera_info", opts.camera_info_topic, mapping, meta)
        own = None if info_topic in topics or opts.camera_info_topic else _meta_camera(meta)
        if own is not None:
            info_topic, camera = None, own  # a skysense export's own camera
        elif _check_topic("camera_info", info_topic, src, topics, log, [m.CAMERA_INFO]) is None:
            info_topic = None
    mask, src = _pick("mask", opts.mask_topic, mapping, meta)
    if mask not in topics and src == DEFAULT_NAME:
        mask = None
    elif _check_topic("mask", mask, src, topics, log, [m.IMAGE, m.COMPRESSED]) is None:
        mask = None
    conv = opts.conventions or (
        Conventions.parse(meta["conventions"]) if meta.get("conventions") else Conventions()
    )
    origin = opts.origin or _meta_origin(meta)
    roles = _role_specs(topics, opts, mapping, meta, log)
    if "position" in roles and roles["position"].local and origin is None:
        log.add(
            f"positions from {roles['position'].topic} are local x/y/z: give the frame's "
            "origin with --origin LAT,LON,ALT"
        )
        del roles["position"]
    if image_type is None:
        return None
    lever = opts.lever_arm or tuple(
        float(v) for v in (meta.get("clip") or {}).get("lever_arm_body", (0.0, 0.0, 0.0))
    )
    return Plan(
        image,
        image_type,
        mask,
        info_topic,
        camera,
        roles,
        opts.fixed_gimbal,
        conv,
        origin,
        lever,
    )


def _role_specs(
    topics: dict, opts: ImportOptions, mapping: Mapping, meta: dict, log: ProblemLog
) -> dict[str, RoleSpec]:
    chosen = {
        "position": opts.pose_topic or opts.fix_topic,
        "attitude": opts.pose_topic or opts.imu_topic,
        "gimbal": opts.gimbal_topic,
    }
    specs: dict[str, RoleSpec] = {}
    for role in ("position", "attitude", "gimbal"):
        if role == "gimbal" and opts.fixed_gimbal is not None:
            continue
        topic, src = _pick(role, chosen[role], mapping, meta)
        from_mapping = role in mapping.roles and not chosen[role]
        accepted = None if from_mapping else types_for(role)
        msgtype = _check_topic(role, topic, src, topics, log, accepted)
        if msgtype is None:
            continue
        base = (
            mapping.roles[role]
            if from_mapping
            else RoleSpec(
                role,
                topic,
                joints=opts.gimbal_joints,
                unit=opts.gimbal_unit if role == "gimbal" else "rad",
                source=src,
            )
        )
        if opts.stamps == "log":
            base = RoleSpec(
                base.role, base.topic, base.fields, base.joints, base.unit, "log", base.source
            )
        spec = base.resolved(msgtype)
        if spec is None:
            log.add(
                f"topic {topic} ({WHAT[role]}) is {msgtype}: give its fields in a --mapping file"
            )
            continue
        specs[role] = spec
    return specs


def _meta_camera(meta: dict) -> Camera | None:
    """The camera a skysense export recorded in the bag's metadata (clip.yaml's rules)."""
    return parse_camera((meta.get("clip") or {}).get("camera"), Path("metadata"), Problems())


def _meta_origin(meta: dict) -> GeoOrigin | None:
    """The origin a skysense export recorded in the bag's metadata (clip.yaml's rules)."""
    return parse_origin((meta.get("clip") or {}).get("origin"), Path("metadata"), Problems())
