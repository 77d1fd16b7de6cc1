"""Dataset toolkit figures: open time of a 5,488-image dataset and flat memory while iterating.

Writes a toy dataset of MLAD-C's size (5,488 images, 70:30) once into a temporary folder,
then measures ``open_dataset`` wall time (listing only), the RSS while iterating every
sample, and the throughput of ``check_dataset`` and of the default augmenter.

Usage:
    .venv/bin/python benchmarks/bench_datasets.py [--n 5488] [--size 160x120] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np


def _rss_mb() -> float:
    with open("/proc/self/statm") as fh:
        pages = int(fh.read().split()[1])
    import os

    return pages * os.sysconf("SC_PAGE_SIZE") / 2**20


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--n", type=int, default=5488)
    ap.add_argument("--size", default="160x120")
    ap.add_argument("--keep", type=Path, default=None, help="reuse/keep the dataset here")
    args = ap.parse_args()
    w, h = (int(v) for v in args.size.lower().split("x"))

    from skysense.datasets import (
        build_augmenter,
        check_dataset,
        load_augment_config,
        make_toy_dataset,
        open_dataset,
    )

    tmp = Path(tempfile.mkdtemp())
    root = args.keep or tmp / "toy"
    try:
        if not (root / "dataset.yaml").is_file():
            t = time.perf_counter()
            n_val = round(args.n * 0.3)
            make_toy_dataset(root, args.n - n_val, n_val, size=(w, h), seed=0)
            print(f"wrote {args.n} images in {time.perf_counter() - t:.1f} s")
        t = time.perf_counter()
        ds = open_dataset(root, "all")
        open_s = time.perf_counter() - t
        rss = []
        t = time.perf_counter()
        for i, s in enumerate(ds):
            if i % 250 == 0:
                rss.append(_rss_mb())
            assert s.masks.shape[1:] == (h, w)
        iter_s = time.perf_counter() - t
        t = time.perf_counter()
        problems = check_dataset(root)
        check_s = time.perf_counter() - t
        aug = build_augmenter(load_augment_config())
        rng = np.random.default_rng(0)
        samples = [ds[i] for i in range(50)]
        t = time.perf_counter()
        for s in samples:
            aug(s, rng)
        aug_ms = (time.perf_counter() - t) / len(samples) * 1e3
        print(
            json.dumps(
                {
                    "images": len(ds),
                    "size": f"{w}x{h}",
                    "open_s": round(open_s, 4),
                    "iterate_images_per_s": round(len(ds) / iter_s, 1),
                    "rss_mb_first": round(rss[1] if len(rss) > 1 else rss[0], 1),
                    "rss_mb_last": round(rss[-1], 1),
                    "check_s": round(check_s, 1),
                    "check_problems": len(problems),
                    "augment_ms_per_image": round(aug_ms, 2),
                },
                indent=1,
            )
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
