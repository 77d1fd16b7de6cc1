"""A run's grids and points as ROS messages, in ENU axes (REP 103) like grid.bt.

The grids are kept in the clip's NED frame; ROS tools expect ENU, so every message here is in
a frame ``map`` with x east, y north, z up at the clip's origin: (n, e, d) -> (e, n, -d).
"""

from __future__ import annotations

import numpy as np

from skysense.bags.messages import (
    OCCUPANCY_GRID,
    OCTOMAP,
    POINTCLOUD2,
    MessageError,
    header,
    time_msg,
    typestore,
)
from skysense.inference.grid import octree

MAP_FRAME = "map"
_BT_DATA = b"\ndata\n"


def enu(ned: np.ndarray) -> np.ndarray:
    """NED vectors (..., 3) as ENU (..., 3)."""
    v = np.asarray(ned, float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def octomap_binary(keys: np.ndarray, p: np.ndarray, cell_m: float) -> bytes:
    """The binary tree data of a 3D grid, as octomap_msgs carries it: grid.bt less its header.

    Args:
        keys: (K, 3) NED cell indices; p: (K,) probabilities; cell_m: the cell size.
    """
    tree = octree(keys, p, cell_m)
    if tree is None:
        raise MessageError("octomap-python is needed for the 3D grid: pip install octomap-python")
    blob = tree.writeBinary()
    cut = blob.find(_BT_DATA)
    if cut < 0:
        raise MessageError("octomap's binary output has no 'data' line")
    return blob[cut + len(_BT_DATA) :]


def octomap_msg(ns: int, keys: np.ndarray, p: np.ndarray, cell_m: float) -> object:
    """octomap_msgs/Octomap (binary OcTree, the same tree as grid.bt) of a 3D grid."""
    data = np.frombuffer(octomap_binary(keys, p, cell_m), np.int8)
    return typestore().types[OCTOMAP](
        header=header(ns, MAP_FRAME), binary=True, id="OcTree", resolution=float(cell_m), data=data
    )


def occupancy_grid_msg(
    ns: int, keys: np.ndarray, p: np.ndarray, cell_m: float, aircraft_ned: np.ndarray
) -> object:
    """nav_msgs/OccupancyGrid of a 2D grid: probabilities x 100, 0 where no cell is stored.

    The window is the bounding box of the stored cells and the aircraft's cell, so the map
    always shows where the aircraft is. Row y runs north, column x east (ENU), from the
    window's south-west corner.

    Args:
        keys: (M, 2) north, east cell indices; p: (M,) probabilities.
        aircraft_ned: (3,) the camera centre, NED metres.
    """
    t = typestore().types
    here = np.floor(np.asarray(aircraft_ned, float)[:2] / cell_m).astype(np.int64)
    k = np.vstack([np.asarray(keys, np.int64).reshape(-1, 2), here[None]])
    lo, hi = k.min(axis=0), k.max(axis=0)
    rows, cols = (hi - lo + 1).tolist()
    grid = np.zeros((rows, cols), np.int8)
    rel = np.asarray(keys, np.int64).reshape(-1, 2) - lo
    grid[rel[:, 0], rel[:, 1]] = np.clip(np.rint(np.asarray(p, float) * 100), 0, 100).astype(
        np.int8
    )
    pose = t["geometry_msgs/msg/Pose"](
        position=t["geometry_msgs/msg/Point"](
            x=float(lo[1] * cell_m), y=float(lo[0] * cell_m), z=0.0
        ),
        orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    info = t["nav_msgs/msg/MapMetaData"](
        map_load_time=time_msg(ns), resolution=float(cell_m), width=cols, height=rows, origin=pose
    )
    return t[OCCUPANCY_GRID](header=header(ns, MAP_FRAME), info=info, data=grid.reshape(-1))


def pointcloud_msg(ns: int, points_ned: np.ndarray) -> object:
    """sensor_msgs/PointCloud2 of NED points (N, 3): x, y, z float32, ENU, little-endian."""
    t = typestore().types
    xyz = enu(np.asarray(points_ned, float).reshape(-1, 3)).astype("<f4")
    fields = [
        t["sensor_msgs/msg/PointField"](name=n, offset=4 * i, datatype=7, count=1)
        for i, n in enumerate("xyz")
    ]
    return t[POINTCLOUD2](
        header=header(ns, MAP_FRAME),
        height=1,
        width=len(xyz),
        fields=fields,
        is_bigendian=False,
        point_step=12,
        row_step=12 * len(xyz),
        data=np.frombuffer(xyz.tobytes(), np.uint8),
        is_dense=True,
    )
