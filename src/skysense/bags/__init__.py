"""ROS bags in and out, without ROS: flight recordings into clips, runs into bags for RViz.

``import_bag`` turns a ROS 1 / ROS 2 bag (camera images, INS fix and attitude, gimbal angles,
CameraInfo) into a clip; ``export_bag`` writes a clip as a ROS 2 bag; ``write_run_bag`` writes a
run's grids and points as octomap_msgs/Octomap, nav_msgs/OccupancyGrid and
sensor_msgs/PointCloud2 at the sample frames' stamps. Everything goes through ``rosbags``
(pure Python); this subpackage is imported only by the bag commands.
"""

from skysense.bags.conventions import Conventions
from skysense.bags.plan import DEFAULT_TOPICS, ImportOptions
from skysense.bags.problems import BagProblems
from skysense.bags.read import ImportSummary, import_bag
from skysense.bags.runbag import RUN_TOPICS, RunBagSummary, write_run_bag
from skysense.bags.write import ExportSummary, export_bag

__all__ = [
    "DEFAULT_TOPICS",
    "RUN_TOPICS",
    "BagProblems",
    "Conventions",
    "ExportSummary",
    "ImportOptions",
    "ImportSummary",
    "RunBagSummary",
    "export_bag",
    "import_bag",
    "write_run_bag",
]
