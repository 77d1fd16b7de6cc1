"""Leave-one-style-out: does a segmenter hold on a look of the world it never trained on?

Renders (or reuses) three datasets with ``skysense sim dataset``:

- ``sim-default``: the original look, 1,000 train + 300 held-out (``bench_train.py``'s data);
- ``sim-styled``: every style except ``--hold-out`` (cloud looks, grounds, sun, roll, sensor
  effects), about 1,000 train + 150 val (the val split calibrates the operating point);
- ``sim-<hold-out>``: 300 images of the held-out cloud look, over all grounds and effects.

Each model in ``--models`` trains with ``bench_train.py`` on default + styled (2,000 images)
for the same wall-clock budget, and is scored on the held-out style and on the original
look's 300 held-out images: mask mAP50, mAP50-95, pixel IoU, and the recall of clouds of at
least 32² px at the model's own operating threshold. ``--ultralytics`` adds YOLOv8n-seg
trained by Ultralytics' trainer on the same data and time, scored by the same evaluator.
``--curve 5,15,30,60`` scores every model (Ultralytics' too) at those CPU minutes of its run.

    .venv/bin/python benchmarks/bench_styles.py [--hold-out towering] [--minutes 15]
        [--models lite0,n] [--ultralytics] [--curve 5,15,30,60] [--out bench-out]

Not a test: figures depend on the machine and on what else runs on it.
"""

from __future__ import annotations

import argparse
import itertools
import json
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable


def _render(out: Path, args: list[str]) -> None:
    if (out / "dataset.yaml").is_file():
        return
    cmd = [PY, "-m", "skysense.cli", "sim", "dataset", "--out", str(out), "--size", "640x480"]
    subprocess.run([*cmd, *args], check=True)


def datasets(root: Path, hold_out: str) -> tuple[Path, Path, Path]:
    """(mix yaml, original-look dataset, held-out-style dataset), rendered where missing."""
    from skysense.sim.styles import hold_out as split_styles

    train, _ = split_styles("all", hold_out)
    default, styled, held = root / "sim-default", root / "sim-styled", root / f"sim-{hold_out}"
    _render(default, ["--n", "1300", "--seed", "1", "--val-frac", str(300 / 1300)])
    styles = ",".join((*train.clouds, *train.grounds, *train.effects))
    _render(styled, ["--n", "1150", "--seed", "2", "--val-frac", "0.13", "--styles", styles])
    _render(held, ["--n", "400", "--seed", "3", "--val-frac", "0.75", "--hold-out", hold_out])
    mix = root / f"mix-{hold_out}" / "dataset.yaml"
    mix.parent.mkdir(parents=True, exist_ok=True)
    mix.write_text(
        f"path: {root.resolve()}\n"
        "train: [sim-default/train/images, sim-styled/train/images]\n"
        "val: [sim-styled/val/images]\nnames: {0: cloud}\nchannels: 3\n",
        encoding="utf-8",
    )
    return mix, default, held


def sky_mix(root: Path, hold_out: str, sky: str = "sim-skyphoto", seed: int = 4) -> Path:
    """The mix plus 1,000 ``skyphoto`` stills (800 train, 200 val): the real-photo recipe.

    Training: the original look, every style but ``hold_out`` (``skyphoto`` among them) and
    the sky-only photographs rendered into ``root/sky`` with ``seed``, 2,800 images, listed in
    ``mix-HOLDOUT-SKY/dataset.yaml``. Validation (which calibrates the operating conf)
    interleaves the sky set's and ``sim-styled``'s val images in ``val.txt``, so the first N
    scored during training hold both: a conf chosen on one look alone did not hold on real
    photographs (issue 23).
    """
    datasets(root, hold_out)
    name = sky
    sky = root / name
    _render(sky, ["--n", "1000", "--seed", str(seed), "--val-frac", "0.2",
                  "--styles", "skyphoto,noise,jpeg,blur"])
    mix = root / f"mix-{hold_out}-{name.removeprefix('sim-')}"
    mix.mkdir(parents=True, exist_ok=True)
    a = sorted((sky / "val" / "images").glob("*.png"))
    b = sorted((root / "sim-styled" / "val" / "images").glob("*.png"))
    both = [p for pair in itertools.zip_longest(a, b) for p in pair if p is not None]
    (mix / "val.txt").write_text("".join(f"{p.resolve()}\n" for p in both), encoding="utf-8")
    (mix / "dataset.yaml").write_text(
        f"path: {root.resolve()}\n"
        f"train: [sim-default/train/images, sim-styled/train/images, {name}/train/images]\n"
        f"val: {(mix / 'val.txt').resolve()}\nnames: {{0: cloud}}\nchannels: 3\n",
        encoding="utf-8",
    )
    return mix / "dataset.yaml"


def _row(name: str, report: dict, held: str, default: str) -> str:
    h, d = report["other_val"][held], report["other_val"][default]
    return (
        f"| {name} | {report['epochs_done']} | {h['mAP50']:.3f} | {h['mAP50_95']:.3f} | "
        f"{h['pixel_iou']:.3f} | {h['operating_recall_large']:.3f} "
        f"(conf {h['operating_conf']:.3f}) | {d['mAP50']:.3f} | {d['pixel_iou']:.3f} |"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hold-out", default="towering")
    ap.add_argument("--minutes", type=float, default=15.0)
    ap.add_argument("--models", default="lite0,n")
    ap.add_argument("--ultralytics", action="store_true")
    ap.add_argument("--out", default="bench-out")
    ap.add_argument("--curve", default="", help="minute marks for every model's curve")
    args = ap.parse_args()
    root = Path(args.out)
    mix, default, held = datasets(root, args.hold_out)
    rows = []
    for model in filter(None, args.models.split(",")):
        out = root / f"styles-{args.hold_out}-{model}"
        cmd = [PY, str(REPO / "benchmarks" / "bench_train.py"), "--model", model,
               "--minutes", str(args.minutes), "--data", str(mix), "--n-train", "2000",
               "--val-during", "100", "--val-data", f"{held},{default}", "--out", str(out)]
        if args.curve:
            cmd += ["--curve", args.curve]
        subprocess.run(cmd, check=True)
        report = json.loads((out / "bench.json").read_text(encoding="utf-8"))
        rows.append(_row(f"skysense {model}", report, str(held), str(default)))
    if args.ultralytics:
        out = root / f"styles-{args.hold_out}-ultralytics"
        cmd = [PY, str(REPO / "benchmarks" / "bench_train_ultralytics.py"),
               "--minutes", str(args.minutes), "--data", str(mix), "--n-train", "2000",
               "--val-data", f"{held},{default}", "--out", str(out)]
        subprocess.run(cmd + (["--curve", args.curve] if args.curve else []), check=True)
        report = json.loads((out / "bench.json").read_text(encoding="utf-8"))
        rows.append(_row("Ultralytics YOLOv8n-seg", report, str(held), str(default)))
    lines = [
        f"Held-out style '{args.hold_out}' ({held}, 300 images), trained {args.minutes:g} min "
        "on the original look + every other style (2,000 images)",
        "",
        "| model | epochs | held-out mask mAP50 | mAP50-95 | pixel IoU | recall ≥32² px at "
        "its conf | original look mAP50 | original look pixel IoU |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    text = "\n".join(lines)
    print(text)
    (root / f"styles-{args.hold_out}.md").write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
