"""Every command in README.md and the user guide runs: the ``sh`` blocks in order, then the
``python`` blocks.

The pages are read in ``PAGES`` order, each building on the ones before (the guide's
training page trains on the dataset its sim page rendered). A command line that appears
verbatim on an earlier page runs once: the README's tour repeats guide commands. Two lines run
elsewhere: ``skysense demo`` (tests/test_demo.py) and ``torchrun`` (two processes,
tests/training/test_training_ddp.py). Blocks
fenced ``bash`` or ``py`` are examples on data the guide does not make (a campaign's own
flights) and do not run.

The data are stand-ins made here: a tiny MLAD-C as downloaded (``augmented_mladc`` with
``mladc.yaml``, and ``full_hd_mladc`` image/mask folders), an MLSD-C pair folder, a SWIMSEG
and a few photos. Sizes are shrunk so the whole chain takes seconds: ``SHRINK`` lists every
rewrite, and nothing else of a command changes, so a renamed option or a wrong argument fails
here.
"""

from __future__ import annotations

import glob
import re
import shlex
import shutil
from pathlib import Path

import cv2
import pytest

pytest.importorskip("torch")

from skysense.cli import main
from skysense.core.paths import REPO_CONFIGS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
#: the pages whose commands run, in order; README last (its tour repeats guide commands)
PAGES = [ROOT / "docs" / name for name in (
    "datasets.md", "sim.md", "training.md", "export.md", "runtime.md", "bags.md",
    "campaigns.md", "run-folder.md",
)] + [README]

#: (pattern, replacement) applied to each command line: smaller data, fewer frames, shorter runs
SHRINK = [
    (r"--n (200|1300) --size 640x480", "--n 8 --size 160x120"),
    (r"(sim clip .*)$", r"\1 --max-frames 8 --size 320x240"),
    (r"(skysense(\.cli)? train .*)$", r"\1 --epochs 1"),
    (r"configs/train/cpu_small\.yaml", "configs/train/ci.yaml"),
    (r"--train-minutes \S+", "--train-minutes 0.1"),
    (r"(?<![\w/.])configs/", f"{REPO_CONFIGS.as_posix()}/"),
]


def page_blocks(page: Path, lang: str) -> list[str]:
    """The fenced blocks of one page in the given language, in order."""
    return re.findall(rf"^```{lang}\n(.*?)^```", page.read_text(encoding="utf-8"), re.M | re.S)


def readme_blocks(lang: str) -> list[str]:
    """The fenced blocks of README.md in the given language, in order."""
    return page_blocks(README, lang)


def commands(pages: list[Path]) -> list[str]:
    """The ``skysense`` and ``torchrun`` lines of the pages' sh blocks, each once, in order."""
    lines = [ln.strip() for page in pages for block in page_blocks(page, "sh")
             for ln in block.splitlines()]
    found = [ln.split("  #")[0].strip() for ln in lines
             if ln.startswith(("skysense ", "torchrun "))]
    return list(dict.fromkeys(found))


def readme_commands() -> list[str]:
    return commands([README])


def _stand_ins(root: Path) -> None:
    from skysense.sim import render_dataset

    aug = root / "MLAD-C" / "augmented_mladc"
    render_dataset(aug, 8, size=(160, 120), seed=3, val_frac=0.4, workers=1)
    (aug / "dataset.yaml").rename(aug / "mladc.yaml")
    for name in ("MLAD-C/full_hd_mladc", "MLSD-C"):
        for sub in ("images", "masks"):
            shutil.copytree(aug / "train" / sub, root / name / sub)
    (root / "photos").mkdir()
    for i, img in enumerate(sorted((aug / "val" / "images").iterdir())):
        cv2.imwrite(str(root / "photos" / f"photo{i}.jpg"), cv2.imread(str(img)))
    # SWIMSEG as its authors publish it: images/NNNN.png, GTmaps/NNNN_GT.png, metadata.csv
    swim = root / "SWIMSEG"
    (swim / "images").mkdir(parents=True)
    (swim / "GTmaps").mkdir()
    rows = ["Number,Date,Time,Fnumber,ShutterSpeed,ISO,Elevation,Azimuth"]
    pairs = zip(sorted((aug / "train" / "images").iterdir()),
                sorted((aug / "train" / "masks").iterdir()), strict=True)
    for i, (img, mask) in enumerate(pairs, start=1):
        shutil.copyfile(img, swim / "images" / f"{i:04d}.png")
        cv2.imwrite(str(swim / "GTmaps" / f"{i:04d}_GT.png"), (cv2.imread(str(mask), 0) > 0) * 255)
        rows.append(f"{i:04d},2014062{i % 3},1{i}0000,9,1,200,36,0")
    (swim / "metadata.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")


def _shrink(line: str) -> list[str]:
    for pattern, repl in SHRINK:
        line = re.sub(pattern, repl, line)
    args: list[str] = []
    for word in shlex.split(line)[1:]:
        args += sorted(glob.glob(word)) if "*" in word else [word]
    return args


def test_readme_has_the_tour() -> None:
    """The five-minute tour: render, train, export, run, report, and the demo."""
    tour = readme_commands()
    for job in (
        "skysense sim dataset",
        "skysense train --config",
        "skysense export --weights",
        "skysense run --clip",
        "skysense report",
    ):
        assert any(c.startswith(job) for c in tour), job
    assert "make demo" in README.read_text(encoding="utf-8")


def test_readme_tour_is_in_the_guide() -> None:
    """Each tour command is also on a guide page, so the guide explains what the tour runs."""
    guide = set(commands(PAGES[:-1]))
    assert [c for c in readme_commands() if c not in guide] == []


def test_readme_commands_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _stand_ins(tmp_path)
    monkeypatch.chdir(tmp_path)
    for line in commands(PAGES):
        if line.startswith("skysense demo"):
            continue  # tests/test_demo.py runs the demo
        args = _shrink(line)
        if line.startswith("torchrun "):
            continue  # tests/training/test_training_ddp.py runs it (two real processes)
        assert main(args) == 0, f"command failed: {line}\n(run as: skysense {args})"
    for page in PAGES:
        for block in page_blocks(page, "python"):
            exec(compile(block, str(page), "exec"), {})
