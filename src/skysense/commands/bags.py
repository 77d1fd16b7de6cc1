"""``skysense data import-bag`` / ``export-bag`` and the ``--bag-out`` option of run and report.

The commands parse options into ``skysense.bags`` calls; rosbags is imported only when one
of them runs.
"""

from __future__ import annotations

from pathlib import Path

import click

from skysense.commands._common import GEO_POINT, POSITIVE, FiniteFloat, OptionInt, Vector3

STORAGE = click.Choice(["sqlite3", "mcap"])


class BagPathType(click.ParamType):
    """A rosbag2 folder to write, checked before a run spends minutes on it.

    A ``.bag`` name is refused (rosbags and ROS tools take it for a ROS 1 file). With
    ``replace`` (run's and report's bags, rewritten with the run) an earlier bag may be there
    but nothing else; without it the writer refuses any existing path itself.
    """

    name = "BAG"

    def __init__(self, replace: bool) -> None:
        self.replace = replace

    def convert(
        self, value: object, param: click.Parameter | None, ctx: click.Context | None
    ) -> Path:
        path = Path(str(value))
        if path.suffix == ".bag":
            self.fail(
                f"{path}: a .bag name means a ROS 1 bag to ROS tools; name the ROS 2 bag "
                "folder without it (e.g. runs/c250-bag)",
                param,
                ctx,
            )
        if self.replace and path.exists() and not (path / "metadata.yaml").is_file():
            self.fail(f"{path}: exists and is not a rosbag2 folder", param, ctx)
        return path


#: ``--bag-out`` / ``--bag``: a run's bag, replaced when the run is
BAG_OUT = BagPathType(replace=True)
NEW_BAG = BagPathType(replace=False)


#: a lever arm, m: the camera sits on the aircraft, within 100 m of its INS
LEVER_ARM = Vector3(limit=100.0)
#: gimbal angles, deg
GIMBAL_ANGLES = Vector3(limit=360.0, names="PAN,TILT,ROLL")
#: images a second to keep, and every N-th image (ImportOptions' bounds)
KEEP_FPS = FiniteFloat(0.0, 1000.0, low_open=True)
EVERY = OptionInt(1, 1_000_000)


def _names(value: str) -> tuple[str, str, str]:
    parts = tuple(v.strip() for v in value.split(","))
    if len(parts) != 3 or not all(parts):
        raise click.BadParameter(
            f"expected three joint names, got {value!r}", param_hint="--gimbal-joints"
        )
    return parts


def axes_options(defaults: tuple[str, str] | None, world_help: str, body_help: str):
    """``--world`` (ned, enu) and ``--body`` (frd, flu), the axes a bag's attitudes are in.

    Args:
        defaults: (world, body) shown as defaults, or None for no default (None values).
        world_help, body_help: the options' help texts.
    """

    def decorate(f):
        for name, choices, default, text in (
            ("--body", ["frd", "flu"], defaults and defaults[1], body_help),
            ("--world", ["ned", "enu"], defaults and defaults[0], world_help),
        ):
            f = click.option(name, type=click.Choice(choices), default=default,
                             show_default=defaults is not None, help=text)(f)
        return f

    return decorate


def _conventions(world: str | None, body: str | None):
    from skysense.bags import Conventions

    if world is None and body is None:
        return None
    return Conventions(world or "ned", body or "frd")


@click.command("import-bag")
@click.argument("bag", type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(path_type=Path), help="Clip folder to create."
)
@click.option("--image-topic", help="sensor_msgs/Image or CompressedImage [/camera/image_raw].")
@click.option("--camera-info-topic", help="sensor_msgs/CameraInfo [/camera/camera_info].")
@click.option(
    "--camera",
    "camera_file",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="Intrinsics YAML (ROS calibration file or clip.yaml) instead of CameraInfo.",
)
@click.option(
    "--mask-topic", help="Cloud masks (mono8), matched by stamp [/camera/mask if present]."
)
@click.option("--fix-topic", help="sensor_msgs/NavSatFix [/ins/fix].")
@click.option("--imu-topic", help="sensor_msgs/Imu (orientation) [/ins/imu].")
@click.option(
    "--pose-topic",
    help="PoseStamped / PoseWithCovarianceStamped / Odometry in a local "
    "frame at --origin, instead of --fix-topic and --imu-topic.",
)
@click.option("--gimbal-topic", help="JointState or Vector3Stamped [/gimbal/joint_states].")
@click.option(
    "--gimbal-joints",
    default="pan,tilt,roll",
    show_default=True,
    help="JointState names of pan, tilt and roll.",
)
@click.option(
    "--gimbal-unit",
    type=click.Choice(["rad", "deg"]),
    default="rad",
    show_default=True,
    help="Unit of the gimbal topic's angles (JointState: rad).",
)
@click.option(
    "--fixed-gimbal",
    type=GIMBAL_ANGLES,
    metavar="PAN,TILT,ROLL",
    help="A camera fixed to the body: its angles in degrees (no gimbal topic).",
)
@click.option(
    "--mapping",
    type=click.Path(exists=True, dir_okay=False, path_type=Path),
    help="YAML naming the fields of custom message types (see skysense.bags.mapping).",
)
@axes_options(
    None,
    "Frame of attitudes and local positions [the bag's skysense record, else ned].",
    "Body and gimbal axes [the bag's skysense record, else frd].",
)
@click.option("--origin", type=GEO_POINT, metavar="LAT,LON,ALT",
              help="The clip's NED origin [the first frame's].")
@click.option(
    "--lever-arm", type=LEVER_ARM, metavar="X,Y,Z",
    help="Camera centre from the INS point, FRD, m [0,0,0].",
)
@click.option(
    "--every", type=EVERY, default=1, show_default=True, help="Keep every N-th image."
)
@click.option("--fps", type=KEEP_FPS, default=None,
              help="Keep at most this many images a second.")
@click.option(
    "--max-gap",
    type=POSITIVE,
    default=1.5,
    show_default=True,
    help="Longest navigation silence (s) a frame may be interpolated across.",
)
@click.option(
    "--stamps",
    type=click.Choice(["header", "log"]),
    default="header",
    show_default=True,
    help="header.stamp, or the bag's receive time (for drivers that leave it zero).",
)
def import_bag_cmd(bag: Path, out: Path, mapping: Path | None, **kw) -> None:
    """Convert a ROS 2 (sqlite3, MCAP) or ROS 1 bag into a clip, without ROS.

    Frames are written at their image stamps; the INS position is interpolated to them
    linearly, the attitude by slerp, the gimbal angles linearly. Missing topics, navigation
    gaps longer than --max-gap and stamps out of order are listed one per line; then the
    command exits 1 and writes nothing.

    \b
    Examples:
      skysense data import-bag flight --out flight-clip --world enu --body flu
      skysense data import-bag flight.mcap --out f10 --fps 10 --camera cam.yaml
      skysense data import-bag flight --out f --pose-topic /odom --origin 47.9,11.6,1500
    """
    from skysense.bags import BagProblems, ImportOptions, import_bag
    from skysense.core.errors import ConfigError
    from skysense.geometry.geodesy import GeoOrigin

    origin = kw.pop("origin")
    kw.update(
        gimbal_joints=_names(kw["gimbal_joints"]),
        conventions=_conventions(kw.pop("world"), kw.pop("body")),
        origin=None if origin is None else GeoOrigin(*origin),
        max_gap_s=kw.pop("max_gap"),
    )
    try:
        opts = ImportOptions(**kw)
    except ConfigError as exc:  # options that contradict each other
        raise click.UsageError(exc.message) from None
    try:
        s = import_bag(bag, out, opts, mapping=mapping)
    except BagProblems as exc:
        for p in exc.problems:  # diagnostics, like the count: stderr
            click.echo(str(p), err=True)
        click.echo(f"{len(exc.problems)} problem(s) in {bag}; nothing written", err=True)
        raise click.exceptions.Exit(1) from None
    for note in s.notes:
        click.echo(f"note: {note}", err=True)
    thinned = f", {s.thinned} of {s.images} images thinned out" if s.thinned else ""
    click.echo(f"wrote {s.frames} frames ({s.masks} with masks){thinned} from {bag} to {s.out}")


@click.command("export-bag")
@click.argument("clip", type=click.Path(path_type=Path))
@click.option("--out", required=True, type=NEW_BAG, help="Bag folder to create.")
@axes_options(
    ("ned", "frd"),
    "Frame the attitudes are written in (enu: ROS REP 103).",
    "Body and gimbal axes (flu: ROS REP 103).",
)
@click.option("--storage", type=STORAGE, default="sqlite3", show_default=True)
@click.option(
    "--compressed",
    is_flag=True,
    help="Images as CompressedImage holding the frame files' own PNG/JPEG bytes.",
)
def export_bag_cmd(
    clip: Path, out: Path, world: str, body: str, storage: str, compressed: bool
) -> None:
    """Write a clip as a ROS 2 bag: images, CameraInfo, NavSatFix, Imu, JointState, masks.

    The clip's origin, lever arm and truth travel in the bag's metadata, so import-bag
    gives the same clip back.

    \b
    Examples:
      skysense data export-bag clip250 --out clip250-bag
      skysense data export-bag clip250 --out clip250-ros --world enu --body flu --storage mcap
    """
    from skysense.bags import Conventions, export_bag

    s = export_bag(clip, out, Conventions(world, body), storage=storage, compressed=compressed)
    click.echo(f"wrote {s.frames} frames to {s.out} ({', '.join(s.topics.values())})")


def write_bag(run_dir: Path, bag: Path) -> None:
    """Write a run's bag (``--bag-out`` of run, ``--bag`` of report) and say where."""
    from skysense.bags import write_run_bag

    s = write_run_bag(run_dir, bag)
    click.echo(f"wrote {s.out}: " + ", ".join(f"{n} x {t}" for t, n in s.messages.items()))
