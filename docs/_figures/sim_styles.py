"""Makes docs/img/sim_styles.png: one rendered still per cloud style, its exact mask outlined.

Run from the repository root: ``python docs/_figures/sim_styles.py`` (about a minute on two
cores). The figure on the "Synthetic data" page is this script's output, committed.
"""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path

import cv2
import numpy as np

from skysense.sim import render_dataset

STYLES = ("cumulus", "puffy", "backlit", "towering", "stratocumulus", "skyphoto")
SIZE = (320, 240)
OUT = Path(__file__).resolve().parents[1] / "img" / "sim_styles.png"


def main() -> None:
    tiles = []
    with tempfile.TemporaryDirectory() as tmp:
        for i, style in enumerate(STYLES):
            root = Path(tmp) / style
            render_dataset(root, 3, size=SIZE, seed=10 + i, val_frac=0.0, workers=1,
                           styles=style)
            rows = list(csv.DictReader((root / "styles.csv").open(encoding="utf-8")))
            # the still with the most cloud shows the style best
            best = max(rows, key=lambda r: cv2.imread(
                str(root / r["split"] / "masks" / f"{r['stem']}.png"), 0).mean())
            split, stem = best["split"], best["stem"]
            image = next((root / split / "images").glob(f"{stem}.*"))
            img = cv2.imread(str(image))
            mask = cv2.imread(str(root / split / "masks" / f"{stem}.png"), 0) > 0
            contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                           cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(img, contours, -1, (0, 220, 255), 1)
            cv2.rectangle(img, (0, 0), (SIZE[0] - 1, 22), (0, 0, 0), -1)
            cv2.putText(img, style, (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1,
                        cv2.LINE_AA)
            tiles.append(img)
    rows = [np.hstack(tiles[i:i + 3]) for i in (0, 3)]
    cv2.imwrite(str(OUT), np.vstack(rows))
    print(OUT)


if __name__ == "__main__":
    main()
