# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Tutorial: rendered clouds to an occupancy grid
#
# This tutorial runs the whole chain in Python, on one machine and without downloading
# anything: it renders a small dataset of airborne cloud scenes, trains a segmenter on it for
# two minutes, exports the model to ONNX, segments an image with the torch-free runtime, and
# flies the paper's approach with that model to get the occupancy grids and a report.
#
# It is a [jupytext](https://jupytext.readthedocs.io) percent script: run it as
# `python docs/tutorial.py`, or open it as a notebook with `jupytext --to notebook`. It
# needs the `train` extra (`make setup` installs it). The test suite runs it on tiny sizes
# (`SKYSENSE_TUTORIAL_QUICK=1`, `tests/docs/test_tutorial.py`), so it cannot drift from
# the code.

# %%
# ruff: noqa: E402 (each cell imports what its step uses, as a notebook reads best)
import os
from pathlib import Path

QUICK = os.environ.get("SKYSENSE_TUTORIAL_QUICK") == "1"  # the test suite's tiny sizes
WORK = Path(os.environ.get("SKYSENSE_TUTORIAL_DIR", "tutorial-out"))

N_IMAGES = 8 if QUICK else 300          # rendered stills, train and val
SIZE = (160, 120) if QUICK else (640, 480)
TRAIN = {"imgsz": 128, "epochs": 1, "threads": 1} if QUICK else {"time_budget_min": 2.0}
CLIP = {"max_frames": 8, "size": (320, 240)} if QUICK else {"max_frames": 120}

# %% [markdown]
# ## 1. Render a dataset
#
# `render_dataset` writes the MLAD-C layout (images, YOLO polygon labels, binary masks,
# `dataset.yaml`) with exact masks: a pixel is cloud where the cloud's opacity along its ray,
# before haze, is at least 0.5. The same seed renders the same pixels.

# %%
from skysense.datasets import open_dataset
from skysense.sim import render_dataset

data = WORK / "synth"
# workers=1: one process, so the script also runs as a plain `python docs/tutorial.py`
# (a process pool would re-run an unguarded script in each worker)
summary = render_dataset(data, N_IMAGES, size=SIZE, seed=1, workers=1)
val = open_dataset(data, "val")
print(summary)
print(f"{len(val)} val images, first one {val[0].image.shape}, "
      f"cloud fraction {val[0].cloud_mask.mean():.2f}")

# %% [markdown]
# ## 2. Train for two minutes
#
# `configs/train/cpu_small.yaml` is the recipe for a CPU: the `n` model (MobileNetV4 encoder,
# YOLOv8-seg head), 384×288 input, images cached in memory, bfloat16 where the CPU has it.
# `time_budget_min` stops after the epoch in which two minutes passed. The run folder holds
# `results.csv`, `last.pt`, `best.pt` and `plots/`.

# %%
from skysense.core.paths import config_path
from skysense.training import load_train_config, train

cfg = load_train_config(config_path("train/cpu_small.yaml"),
                        overrides={**TRAIN, "out": str(WORK / "run")})
result = train(cfg, data=data, show_progress=False)
print(f"{result.best}: mask mAP50 {result.metrics['mAP50']:.3f}, "
      f"pixel IoU {result.metrics['pixel_iou']:.3f} on the val images")

# %% [markdown]
# ## 3. Export to ONNX
#
# The export has Ultralytics' YOLOv8-seg layout and metadata, so any YOLOv8-seg runtime
# reads it. The file is written only after its outputs match torch's on the dataset's val
# images; it also carries `conf`, the model's operating threshold.

# %%
from skysense.export import export_onnx

onnx_file = WORK / "model.onnx"
exported = export_onnx(result.best, onnx_file)
print(exported.path, "largest |onnx - torch| per output:", exported.parity.max_abs)

# %% [markdown]
# ## 4. Segment with the runtime
#
# `Segmenter` needs only numpy, OpenCV and onnxruntime: this is what runs on board. It reads
# the model's input size and threshold from the file. The pixel IoU against the rendered
# truth says how well two minutes of training did.

# %%
import numpy as np

from skysense.inference import Segmenter

seg = Segmenter(onnx_file)
found = seg(val[0].image)
truth = val[0].cloud_mask
iou = np.logical_and(found.cloud_mask, truth).sum() / max(np.logical_or(found.cloud_mask,
                                                                         truth).sum(), 1)
print(f"conf {seg.conf:.3f} ({seg.conf_source}); {len(found.scores)} clouds; "
      f"pixel IoU {iou:.2f} on one val image")

# %% [markdown]
# ## 5. Fly the paper's approach
#
# `paper-approach` is the paper's evaluation flight: straight and level at 1,500 m towards
# cumulus 15 km ahead, here at 250 kt. `run_clip` runs the estimation pipeline
# (`configs/pipeline/default.yaml`) with the model segmenting, and writes the run folder;
# `build_report` turns it into `report.html`.

# %%
from skysense.formats import read_clip
from skysense.inference import load_pipeline_config
from skysense.inference.runner import run_clip
from skysense.report import build_report
from skysense.sim import load_scenario, render_clip

scenario = load_scenario("paper-approach", speed_kt=250, **CLIP)
render_clip(scenario, WORK / "clip250", workers=1)
run = run_clip(read_clip(WORK / "clip250"), WORK / "run-250kt", load_pipeline_config("default"),
               segmenter=seg, show_progress=False, rng=np.random.default_rng(0))
page = build_report(run.out)
m = run.metrics
print(f"{m['sample_frames']} sample frames, inside share < 7 km {m['inside_share_lt7km']}, "
      f"first inside cell at {m['first_inside_m']} m; open {page}")

# %% [markdown]
# ## Where next
#
# - [Training and evaluation](training.md): longer runs, the pretrained `lite0`, DDP.
# - [Runtime and estimation](runtime.md): every stage and config key of the pipeline.
# - [The run folder and the report](run-folder.md): what each file in `run-250kt/` holds.
