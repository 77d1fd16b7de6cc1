"""``clip.yaml`` and ``truth.yaml``: parsed once, every problem collected (DESIGN.md "Clips").

Both ``skysense data check`` and ``read_clip`` use these functions, so they accept and refuse
the same files. Keys beyond the format's are allowed and kept (``ClipInfo.extra``): a clip
recorded by another tool may carry its own.
"""

from __future__ import annotations

import math
from pathlib import Path

from skysense.core.problems import Problems
from skysense.formats.clip_types import ClipInfo, NavAccuracy, TruthCloud
from skysense.formats.ranges import ALT_RANGE_M, LAT_RANGE_DEG, LON_RANGE_DEG, out_of_range
from skysense.geometry.camera import Camera
from skysense.geometry.geodesy import GeoOrigin

CLIP_FORMAT = "skysense-clip/1"
CAMERA_KEYS = ("width", "height", "fx", "fy", "cx", "cy")
KNOWN_KEYS = ("format", "fps", "camera", "origin", "lever_arm_body", "nav_accuracy")
NAV_ACCURACY_KEYS = ("position_m", "attitude_deg", "time_offset_s")
DIST_LENGTHS = (4, 5, 8, 12, 14)  #: OpenCV's distortion vector lengths
#: the largest lever arm component, m (as --lever-arm): further from its INS is a unit slip
LEVER_ARM_MAX_M = 100.0
#: the largest focal length, px (a 0.02 deg field of view over 4,000 px)
MAX_FOCAL_PX = 1e7
#: the largest distortion coefficient's magnitude (OpenCV's rational terms reach the hundreds)
MAX_DIST_COEFF = 1e4
#: the largest stated 1-sigma accuracies: a position known to 100 km, an attitude to 180 deg
MAX_NAV_SIGMA = {"position_m": 1e5, "attitude_deg": 180.0}
#: the strongest wind, m/s (as --wind-ned)
MAX_WIND_MS = 150.0


def is_number(v: object) -> bool:
    """A finite int or float (not a bool)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _three_numbers(v: object) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(is_number(x) for x in v)


def parse_camera(cam: object, path: Path, probs: Problems) -> Camera | None:
    """clip.yaml's ``camera`` mapping as a Camera; None, with the problems added, if invalid."""
    if not isinstance(cam, dict):
        probs.add(path, "camera intrinsics missing (camera: {width, height, fx, fy, cx, cy, dist})")
        return None
    n = len(probs)
    for k in CAMERA_KEYS:
        v = cam.get(k)
        if not is_number(v):
            probs.add(path, f"camera.{k} must be a number, got {v!r:.40}")
        elif k in ("width", "height", "fx", "fy") and v <= 0:
            probs.add(path, f"camera.{k} must be positive, got {v!r}")
        elif k in ("width", "height") and v != int(v):
            probs.add(path, f"camera.{k} must be a whole number, got {v!r}")
    dist = cam.get("dist", [0, 0, 0, 0, 0])
    _camera_ranges(cam, dist, path, probs)
    if len(probs) > n:
        return None
    try:
        return Camera(
            int(cam["width"]),
            int(cam["height"]),
            float(cam["fx"]),
            float(cam["fy"]),
            float(cam["cx"]),
            float(cam["cy"]),
            tuple(float(v) for v in dist),
        )
    except Exception as exc:  # the camera's own checks (ConfigError, ValueError)
        probs.add(path, f"camera: {getattr(exc, 'message', exc)}")
        return None


def _camera_ranges(cam: dict, dist: object, path: Path, probs: Problems) -> None:
    """The bounds of a camera's numbers beyond their sign: focal length, principal point,
    distortion (each a problem on its own)."""
    for k in ("fx", "fy"):
        v = cam.get(k)
        if is_number(v) and v > MAX_FOCAL_PX:
            probs.add(path, f"camera.{k} must be at most {MAX_FOCAL_PX:g} px, got {v!r}")
    for k, size in (("cx", "width"), ("cy", "height")):
        v, n = cam.get(k), cam.get(size)
        if is_number(v) and is_number(n) and n > 0 and not -n <= v <= 2 * n:
            probs.add(path, f"camera.{k} must lie within [-{size}, 2 {size}] "
                      f"(the principal point near the image), got {v!r}")
    if not (
        isinstance(dist, list) and len(dist) in DIST_LENGTHS and all(is_number(v) for v in dist)
    ):
        probs.add(path, f"camera.dist must be 4, 5, 8, 12 or 14 numbers, got {dist!r:.60}")
    elif any(abs(v) > MAX_DIST_COEFF for v in dist):
        probs.add(path, f"camera.dist coefficients must lie within ±{MAX_DIST_COEFF:g}, "
                  f"got {dist!r:.60}")


def parse_origin(org: object, path: Path, probs: Problems) -> GeoOrigin | None:
    """clip.yaml's ``origin`` mapping; None, with the problems added, if invalid or out of range."""
    if not isinstance(org, dict) or not all(is_number(org.get(k)) for k in ("lat", "lon", "alt")):
        probs.add(path, f"origin must be a mapping with numeric lat, lon, alt, got {org!r:.80}")
        return None
    bad = [
        msg
        for key, rng in (("lat", LAT_RANGE_DEG), ("lon", LON_RANGE_DEG), ("alt", ALT_RANGE_M))
        if (msg := out_of_range(f"origin.{key}", org[key], rng))
    ]
    for msg in bad:
        probs.add(path, msg)
    return None if bad else GeoOrigin(float(org["lat"]), float(org["lon"]), float(org["alt"]))


def check_lever_arm(lever: object, path: Path, probs: Problems) -> bool:
    """``lever_arm_body``: three numbers (m, FRD), each within ±``LEVER_ARM_MAX_M``."""
    if not _three_numbers(lever):
        probs.add(path, f"lever_arm_body must be three numbers, got {lever!r:.60}")
        return False
    if any(abs(v) > LEVER_ARM_MAX_M for v in lever):  # type: ignore[union-attr]
        probs.add(path, f"lever_arm_body must lie within ±{LEVER_ARM_MAX_M:g} m, got {lever}")
        return False
    return True


def check_optional_keys(data: dict, path: Path, probs: Problems) -> None:
    """The optional keys (``wind_ned``, ``time_origin_ns``, ``terrain_alt_m``, ``sim``,
    ``truth_motion``, ``nav_accuracy``): what clip.yaml and a bag's recorded header share."""
    _optional_keys(data, path, probs)
    _nav_accuracy(data, path, probs)


def _optional_keys(data: dict, path: Path, probs: Problems) -> None:
    """The optional keys whose type the scoring relies on (DESIGN.md)."""
    wind = data.get("wind_ned")
    if "wind_ned" in data and (
        not _three_numbers(wind) or any(abs(v) > MAX_WIND_MS for v in wind)  # type: ignore[union-attr]
    ):
        probs.add(path, f"wind_ned must be three numbers within ±{MAX_WIND_MS:g} m/s, "
                  f"got {wind!r:.60}")
    ns = data.get("time_origin_ns", 0)
    if isinstance(ns, bool) or not isinstance(ns, int):
        probs.add(path, f"time_origin_ns must be a whole number of ns, got {ns!r:.40}")
    if "terrain_alt_m" in data and (
        not is_number(data["terrain_alt_m"])
        or out_of_range("terrain_alt_m", data["terrain_alt_m"], ALT_RANGE_M)
    ):
        probs.add(
            path,
            f"terrain_alt_m must be a height in m within {ALT_RANGE_M}, "
            f"got {data['terrain_alt_m']!r:.40}",
        )
    if "sim" in data and not isinstance(data["sim"], dict):  # nav_accuracy: _nav_accuracy
        probs.add(path, f"sim must be a mapping, got {data['sim']!r:.60}")
    elif isinstance(data.get("sim"), dict) and "truth_time_s" in data["sim"]:
        t0 = data["sim"]["truth_time_s"]  # the scoring's time of the truth boxes
        if not is_number(t0):
            probs.add(path, f"sim.truth_time_s must be a number (s), got {t0!r:.40}")
    if "truth_motion" in data:
        name = data["truth_motion"]
        if not isinstance(name, str) or not _inside_clip(name):
            probs.add(
                path,
                f"truth_motion must name a file inside the clip folder "
                f"(truth_motion.csv), got {name!r:.60}",
            )


def _inside_clip(name: str) -> bool:
    """A relative path inside the clip folder: not empty, not absolute, no ``..``."""
    parts = name.replace("\\", "/").split("/")
    return bool(name.strip()) and parts[0] != "" and ".." not in parts and ":" not in parts[0]


def _nav_accuracy(data: dict, path: Path, probs: Problems) -> NavAccuracy | None:
    """The optional ``nav_accuracy`` mapping: positive finite numbers; defaults when absent."""
    acc = data.get("nav_accuracy")
    if acc is None:
        return NavAccuracy()
    if not isinstance(acc, dict):
        probs.add(
            path,
            "nav_accuracy must be a mapping {position_m, attitude_deg, time_offset_s}, "
            f"got {acc!r:.60}",
        )
        return None
    n = len(probs)
    for k in acc:
        if k not in NAV_ACCURACY_KEYS:
            probs.add(
                path, f"nav_accuracy: unknown key {k!r:.40} (known: {', '.join(NAV_ACCURACY_KEYS)})"
            )
    values = {}
    for k in NAV_ACCURACY_KEYS:
        v = acc.get(k, getattr(NavAccuracy(), k))
        if k == "time_offset_s":
            if not is_number(v) or abs(v) >= 60:
                probs.add(path, f"nav_accuracy.{k} must be a number within ±60 s, got {v!r:.40}")
            else:
                values[k] = float(v)
        elif not is_number(v) or not 0 < v <= MAX_NAV_SIGMA[k]:
            probs.add(path, f"nav_accuracy.{k} must be a positive number up to "
                      f"{MAX_NAV_SIGMA[k]:g}, got {v!r:.40}")
        else:
            values[k] = float(v)
    return NavAccuracy(**values) if len(probs) == n else None


def parse_clip_yaml(data: object, path: Path, probs: Problems | None = None) -> ClipInfo | None:
    """Parse the contents of a clip.yaml.

    Args:
        data: what the YAML file holds.
        path: the file, for the problems.
        probs: where problems go; None raises the first as a DataError.

    Returns:
        The header, or None when anything is wrong.
    """
    own = Problems() if probs is None else probs
    n = len(own)
    info = None
    if not isinstance(data, dict):
        own.add(path, "clip.yaml must be a mapping")
    else:
        if data.get("format") != CLIP_FORMAT:
            own.add(path, f"format must be '{CLIP_FORMAT}', got {data.get('format')!r:.40}")
        fps = data.get("fps")
        if not is_number(fps) or fps <= 0:
            own.add(path, f"fps must be a positive number, got {fps!r:.40}")
        camera = parse_camera(data.get("camera"), path, own)
        origin = parse_origin(data.get("origin"), path, own)
        lever = data.get("lever_arm_body", [0.0, 0.0, 0.0])
        check_lever_arm(lever, path, own)
        _optional_keys(data, path, own)
        acc = _nav_accuracy(data, path, own)
        if len(own) == n and camera is not None and origin is not None and acc is not None:
            info = ClipInfo(
                fps=float(fps),
                camera=camera,
                origin=origin,
                lever_arm_body=tuple(float(v) for v in lever),
                extra={k: v for k, v in data.items() if k not in KNOWN_KEYS},
                nav_accuracy=acc,
            )
    if probs is None:
        own.raise_first()
    return info


def parse_truth(data: object, path: Path, probs: Problems | None = None) -> list[TruthCloud]:
    """Parse truth.yaml's ``clouds`` list (three finite numbers each, positive sizes).

    ``probs``: where problems go; None raises the first as a DataError.
    """
    own = Problems() if probs is None else probs
    clouds: list[TruthCloud] = []
    if not isinstance(data, dict) or not isinstance(data.get("clouds"), list):
        own.add(path, "truth.yaml must hold 'clouds: [...]'")
        data = {"clouds": []}
    for i, c in enumerate(data["clouds"]):
        if not isinstance(c, dict):
            own.add(path, f"clouds[{i}] must be a mapping")
            continue
        ok = True
        for key in ("center_ned", "size_ned"):
            v = c.get(key)
            if not _three_numbers(v):
                own.add(path, f"clouds[{i}].{key} must be three numbers, got {v!r:.60}")
                ok = False
            elif key == "size_ned" and any(x <= 0 for x in v):
                own.add(path, f"clouds[{i}].size_ned must be positive, got {v}")
                ok = False
        if ok:
            clouds.append(
                TruthCloud(
                    str(c.get("name", f"cloud{i}")),
                    tuple(float(x) for x in c["center_ned"]),
                    tuple(float(x) for x in c["size_ned"]),
                )
            )
    if probs is None:
        own.raise_first()
    return clouds
