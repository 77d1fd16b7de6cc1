"""How many threads a run's OpenCV and BLAS calls may use, set once per process.

``skysense run --threads N`` limited only onnxruntime's threads, while a campaign worker with
``threads: N`` also held OpenCV and BLAS to N: the same run then had both cores for its
OpenCV calls alone and one core in a worker, and their iteration times could not be compared.
Both now go through here. onnxruntime's threads are the session's own (``Segmenter(threads=)``).
"""

from __future__ import annotations

from typing import Any

_LIMITS: dict[str, Any] = {}


def limit_threads(threads: int) -> None:
    """OpenCV and every BLAS / OpenMP pool of this process use ``threads`` threads from now
    on (threadpoolctl; a second call with another count replaces the first)."""
    if _LIMITS.get("threads") == threads:
        return
    import cv2
    from threadpoolctl import threadpool_limits

    cv2.setNumThreads(threads)
    _LIMITS["limits"] = threadpool_limits(limits=threads)
    _LIMITS["threads"] = threads
