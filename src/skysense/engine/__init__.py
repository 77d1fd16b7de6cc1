"""The distributed engine (Dask): a local cluster by default, an existing scheduler by address.

Imported only by the commands that use it (``skysense campaign``, ``skysense sim --scheduler``);
Dask itself comes with the ``campaign`` extra.
"""

from skysense.engine.cluster import check_workers, dashboard, dask_client, local_cores
from skysense.engine.mapping import dask_mapper, render_on

__all__ = ["check_workers", "dashboard", "dask_client", "dask_mapper", "local_cores", "render_on"]
