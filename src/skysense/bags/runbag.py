"""``write_run_bag``: a run folder as a ROS 2 bag, to replay next to the flight in RViz/Foxglove.

At each sample frame's stamp (the clip's ``time_origin_ns`` + t, so an imported flight's
grids line up with its own bag): the 3D grid as octomap_msgs/Octomap (binary, the same tree
as grid.bt), the 2D grid as nav_msgs/OccupancyGrid and the points that entered the grids as
sensor_msgs/PointCloud2, all in frame ``map`` (ENU at the clip's origin, which the bag's
metadata records). The bag is built from the run folder's samples.npz alone, so
``skysense report RUN --bag`` can write it again later.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from skysense.bags.gridmsgs import MAP_FRAME, occupancy_grid_msg, octomap_msg, pointcloud_msg
from skysense.bags.io import bag_writer, write_metadata
from skysense.bags.messages import OCCUPANCY_GRID, OCTOMAP, POINTCLOUD2, typestore
from skysense.formats.run import SAMPLES_FILE
from skysense.formats.samples import read_samples_npz

#: the run bag's topics and their types
RUN_TOPICS = {
    "/skysense/octomap": OCTOMAP,
    "/skysense/grid2d": OCCUPANCY_GRID,
    "/skysense/points": POINTCLOUD2,
}


@dataclass
class RunBagSummary:
    """What ``write_run_bag`` wrote: the bag, and messages per topic (one per sample frame)."""

    out: Path
    messages: dict[str, int]


def write_run_bag(run_dir: str | Path, out: str | Path, storage: str = "sqlite3") -> RunBagSummary:
    """Write a run's grids and points as a ROS 2 bag (aside, then into place).

    An earlier bag at ``out`` is replaced, as a rerun replaces the run folder's files.

    Raises:
        DataError: the run has no samples.npz, or ``out`` is something other than a bag.
    """
    run = read_samples_npz(Path(run_dir) / SAMPLES_FILE)
    ts = typestore()
    counts = dict.fromkeys(RUN_TOPICS, 0)
    with bag_writer(Path(out), storage, replace=True) as writer:
        conns = {
            topic: writer.add_connection(topic, msgtype, typestore=ts)
            for topic, msgtype in RUN_TOPICS.items()
        }
        lat, lon, alt = run.origin
        write_metadata(
            writer,
            {
                "run": str(Path(run_dir).name),
                "frame": f"{MAP_FRAME}: ENU (x east, y north, z up) at the origin",
                "origin": {"lat": lat, "lon": lon, "alt": alt},
                "cell_m": run.cell_m,
                "occupied": run.occupied,
                "time_origin_ns": run.time_origin_ns,
            },
        )
        for s in run.samples:
            ns = run.stamp_ns(s)
            msgs = {
                "/skysense/octomap": octomap_msg(ns, s.keys3d, s.p3d, run.cell_m),
                "/skysense/grid2d": occupancy_grid_msg(
                    ns, s.keys2d, s.p2d, run.cell_m, s.camera_ned
                ),
                "/skysense/points": pointcloud_msg(ns, s.points),
            }
            for topic, msg in msgs.items():
                writer.write(conns[topic], ns, ts.serialize_cdr(msg, RUN_TOPICS[topic]))
                counts[topic] += 1
    return RunBagSummary(Path(out), counts)
