"""The cases of issue 25 tried as a user would: the real ``skysense`` command on bad inputs.

Issue 25 listed bad inputs and faults (a refused or full disk, a 30000x30000 PNG, a model
declaring a 65536x65536 input, ``grid.cell_m: 0.01``, NaN and infinite values, broken bag
metadata, random bytes as a checkpoint) that ended in tracebacks, hangs or multi-GB
allocations. Its must-show: every case holds, with one line, the right exit code, peak RSS
under 1.5 GB and no hang. The regression tests inject most faults in-process; this script
builds each input in a temporary folder, makes the faults real where it can (tmpfs mounts,
read-only remounts and bind mounts, a user without CAP_DAC_OVERRIDE), runs the command in a
child process with a timeout and records its exit code, stderr, wall time and peak RSS.

The child is a tiny launcher that runs ``skysense.cli.main`` and writes its own VmHWM (from
/proc/self/status) to a file at exit: ``ru_maxrss`` of RUSAGE_CHILDREN is the largest of all
children so far, not this one's. Each case then checks that the earlier outputs and inputs it
names are byte for byte as they were and that no ``.staging-``/temp file is left.

PASS: the expected exit code (1 bad input, 2 a bad option value, 0 where the case is that it
now works), exactly one stderr line starting ``error:`` (or, for the problem lists of ``data
check`` and ``import-bag``, problem lines and a summary line, nothing on stdout), the expected
words in it, no traceback, peak RSS < 1500 MB, within the timeout, earlier outputs intact.
Mounting needs root (CAP_SYS_ADMIN); without it those rows say "skipped: cannot mount".

Examples:
    python benchmarks/bench_faults.py
    python benchmarks/bench_faults.py --timeout 120 --out bench-out/faults
    python benchmarks/bench_faults.py --only mem,values
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from skysense.testing import edited_bag, huge_input_onnx, image_bag, zero_png

ROOT = Path(__file__).resolve().parents[1]
RSS_LIMIT_MB = 1500.0
BIG = "30000x30000 = 900 MP is over the 100 MP limit"
RUN = ["--mask-source", "truth", "--no-report"]

# The child: runs the command, then writes its own peak RSS (kB) to the file in $BENCH_HWM.
LAUNCHER = r"""
import os, sys
code = 1
try:
    if sys.argv[1] == "--py":
        exec(sys.argv[2])
        code = 0
    else:
        from skysense.cli import main
        code = main(sys.argv[1:])
finally:
    with open("/proc/self/status") as f:
        hwm = [ln.split()[1] for ln in f if ln.startswith("VmHWM:")][0]
    with open(os.environ["BENCH_HWM"], "w") as f:
        f.write(hwm)
sys.exit(code)
"""


@dataclass
class Case:
    """One row: ``argv`` for ``skysense`` (or ``["--py", code]``) and what must hold."""

    group: str
    name: str
    argv: list[str]
    rc: int = 1
    says: str = ""  # words the first stderr line (or the stdout, for rc 0) must contain
    problems: bool = False  # a problem list: problem lines on stderr, then a summary
    keep: list[Path] = field(default_factory=list)  # must be byte-identical afterwards
    prefix: list[str] = field(default_factory=list)  # e.g. setpriv
    skipped: str = ""


# ----------------------------------------------------------------------------------------------
# inputs


def build(main, w: Path) -> dict[str, Path]:
    """The shared inputs, each made once (in-process: only the cases run as children)."""
    p = {k: w / k for k in ("clip", "ds", "run", "bag")}
    for argv in (
        ["sim", "clip", "--scenario", "paper-approach", "--size", "160x120", "--max-frames", "4",
         "--workers", "1", "--out", str(p["clip"])],
        ["sim", "dataset", "--n", "2", "--size", "64x48", "--workers", "1", "--out", str(p["ds"])],
        ["run", "--clip", str(p["clip"]), *RUN, "--out", str(p["run"])],
        ["data", "export-bag", str(p["clip"]), "--out", str(p["bag"])],
    ):
        with contextlib.redirect_stdout(sys.stderr):
            if main(argv) != 0:
                raise SystemExit(f"building the inputs failed: skysense {' '.join(argv)}")
    return p


# ----------------------------------------------------------------------------------------------
# mounts (root only); every mount is undone by the ExitStack, in a finally


def _sh(*cmd: str) -> bool:
    return subprocess.run(cmd, capture_output=True).returncode == 0


def tmpfs(stack: contextlib.ExitStack, at: Path, size: str = "300k") -> bool:
    at.mkdir(parents=True, exist_ok=True)
    if not _sh("mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(at)):
        return False
    stack.callback(_sh, "umount", "-l", str(at))
    return True


def remount_ro(at: Path) -> bool:
    return _sh("mount", "-o", "remount,ro", str(at))


def bind_ro(stack: contextlib.ExitStack, at: Path) -> bool:
    """``at`` bind-mounted onto itself, read-only: the swap into it gets EBUSY."""
    if not _sh("mount", "--bind", str(at), str(at)):
        return False
    stack.callback(_sh, "umount", "-l", str(at))
    return _sh("mount", "-o", "remount,bind,ro", str(at))


def fill(folder: Path, leave: int) -> None:
    """Fill the filesystem of ``folder`` until ``leave`` bytes are free."""
    st = os.statvfs(folder)
    free = st.f_bavail * st.f_frsize
    with open(folder / "filler", "wb") as f:
        with contextlib.suppress(OSError):
            f.write(bytes(max(0, free - leave)))


# ----------------------------------------------------------------------------------------------
# the cases


def cases(main, w: Path, p: dict[str, Path], stack: contextlib.ExitStack) -> list[Case]:
    clip, ds, run, bag = p["clip"], p["ds"], p["run"], p["bag"]
    big = zero_png(30000, 30000)
    out: list[Case] = []
    fs = "filesystem"

    # -- filesystem (7 + 2) --
    locked = w / "locked"
    locked.mkdir()
    locked.chmod(0o555)
    drop = (["setpriv", "--inh-caps=-dac_override", "--bounding-set=-dac_override"]
            if os.geteuid() == 0 else [])
    c = Case(fs, "--out in a folder without write permission",
             ["run", "--clip", str(clip), *RUN, "--out", str(locked / "run")],
             says="permission denied", keep=[clip], prefix=drop)
    if os.geteuid() == 0 and not shutil.which("setpriv"):
        c.skipped = "skipped: root"
    out.append(c)

    ro = w / "ro"
    mounted = tmpfs(stack, ro)
    if mounted:
        (ro / "mine.txt").write_text("mine")
        mounted = remount_ro(ro)
    no_mount = "" if mounted else "skipped: cannot mount"
    out += [
        Case(fs, "--out on a read-only filesystem",
             ["run", "--clip", str(clip), *RUN, "--out", str(ro / "run")],
             says="read-only filesystem", keep=[clip, ro], skipped=no_mount),
        Case(fs, "data import-bag --out on a read-only filesystem",
             ["data", "import-bag", str(bag), "--out", str(ro / "clip")],
             says="read-only filesystem", keep=[bag, ro], skipped=no_mount),
        Case(fs, "campaign --out on a read-only filesystem",
             ["campaign", str(clip), "--model", "truth", "--no-report", "--workers", "1",
              "--out", str(ro / "camp")],
             says="read-only filesystem", keep=[clip, ro], skipped=no_mount),
    ]

    full = w / "full"
    ok = tmpfs(stack, full)
    if ok:
        fill(full, 8 << 10)
    out.append(Case(fs, "--out on a full disk",
                    ["run", "--clip", str(clip), *RUN, "--out", str(full / "run")],
                    says="no space left on the device", keep=[clip],
                    skipped="" if ok else "skipped: cannot mount"))

    notes = w / "notes.txt"
    notes.write_text("mine")
    out.append(Case(fs, "--out below a regular file (notes.txt/run)",
                    ["run", "--clip", str(clip), *RUN, "--out", str(notes / "run")],
                    says="not a folder", keep=[clip, notes]))

    bound = w / "bound" / "run"
    shutil.copytree(run, bound)
    ok = bind_ro(stack, bound)
    out.append(Case(fs, "report on a read-only bind mount (EBUSY from the swap)",
                    ["report", str(bound)], says="was kept", keep=[bound],
                    skipped="" if ok else "skipped: cannot mount"))

    bagfull = w / "bagfull"
    ok = tmpfs(stack, bagfull)  # 300k: the 4-frame bag is about 350k
    out.append(Case(fs, "data export-bag onto a full disk",
                    ["data", "export-bag", str(clip), "--out", str(bagfull / "bag")],
                    says="no space left", keep=[clip],
                    skipped="" if ok else "skipped: cannot mount"))

    keepfull = w / "keepfull"
    ok = tmpfs(stack, keepfull)
    if ok:
        with contextlib.redirect_stdout(sys.stderr):
            ok = main(["run", "--clip", str(clip), *RUN, "--out", str(keepfull / "run")]) == 0
        fill(keepfull, 16 << 10)
    out.append(Case(fs, "a full disk during run keeps the earlier run and says so",
                    ["run", "--clip", str(clip), *RUN, "--out", str(keepfull / "run")],
                    says=f"the earlier run at {keepfull / 'run'} was kept",
                    keep=[clip, keepfull / "run"], skipped="" if ok else "skipped: cannot mount"))

    # -- memory (5) --
    mem = "memory"
    small = zero_png(32, 24)
    bigbag = image_bag(w / "bigbag", [small, small, big, small])
    bigclip = w / "bigclip"
    shutil.copytree(clip, bigclip)
    (bigclip / "frames" / "000001.png").write_bytes(big)
    cam = w / "bigcam"
    shutil.copytree(clip, cam)
    info = yaml.safe_load((cam / "clip.yaml").read_text())
    info["camera"].update(width=30000, height=30000, cx=15000.0, cy=15000.0)
    (cam / "clip.yaml").write_text(yaml.safe_dump(info, sort_keys=False))
    for f in (cam / "frames").iterdir():
        f.write_bytes(big)
    small = w / "small.png"
    cv2.imwrite(str(small), np.zeros((24, 32, 3), np.uint8))
    model = huge_input_onnx(w / "huge.onnx")
    fine = w / "fine.yaml"
    fine.write_text((ROOT / "configs" / "pipeline" / "default.yaml").read_text()
                    .replace("cell_m: 300.0", "cell_m: 0.01"))
    out += [
        Case(mem, "a 30000x30000 PNG as a CompressedImage (data import-bag)",
             ["data", "import-bag", str(bigbag), "--out", str(w / "bigbag-clip"),
              "--image-topic", "/cam/compressed", "--fixed-gimbal", "0,0,0"],
             says=BIG, problems=True, keep=[bigbag]),
        Case(mem, "data check on a clip with a 30000x30000 frame",
             ["data", "check", str(bigclip)], says=BIG, problems=True, keep=[bigclip]),
        Case(mem, "clip.yaml declaring a 30000x30000 camera (run)",
             ["run", "--clip", str(cam), *RUN, "--out", str(w / "bigcam-run")],
             says=BIG, keep=[cam]),
        Case(mem, "an ONNX model input of 1x3x65536x65536 (segment)",
             ["segment", "--model", str(model), str(small), "--out", str(w / "seg")],
             says="needs 92 GiB, over the 2 GiB budget", keep=[model, small]),
        Case(mem, "grid.cell_m: 0.01 (run)",
             ["run", "--clip", str(clip), *RUN, "--config", str(fine), "--out",
              str(w / "fine-run")], says="needs 1.36 PiB", keep=[clip, fine]),
    ]

    # -- values (9) --
    val = "values"
    cfgs = {}
    for key, text in (("empty", ""), ("cell-inf", "name: mine\ngrid: {cell_m: .inf}\n"),
                      ("extent", "name: mine\ngrid: {extent_m: -5}\n")):
        cfgs[key] = w / f"{key}.yaml"
        cfgs[key].write_text(text)
    scen = w / "nan-heading.yaml"
    scen.write_text("heading_deg: .nan\nclouds: [{name: a, size_m: [500, 500, 500]}]\n")
    meta = {}
    for key, change in (
        ("lever", lambda b: b["clip"].__setitem__("lever_arm_body", ["a", "b", "c"])),
        ("origin", lambda b: b.__setitem__("time_origin_ns", "abc")),
    ):
        meta[key] = edited_bag(bag, w / f"bag-{key}", change)
    runv = ["run", "--clip", str(clip), *RUN, "--out", str(w / "never")]
    out += [
        Case(val, "an empty pipeline config file (run --config empty.yaml)",
             ["run", "--clip", str(clip), *RUN, "--config", str(cfgs["empty"]), "--out",
              str(w / "empty-run")], says="empty config file", keep=[clip]),
        Case(val, "grid.cell_m: .inf", ["run", "--clip", str(clip), *RUN, "--config",
                                        str(cfgs["cell-inf"]), "--out", str(w / "inf-run")],
             says="grid.cell_m must be > 0 and finite, got inf", keep=[clip]),
        Case(val, "grid.extent_m: -5", ["run", "--clip", str(clip), *RUN, "--config",
                                        str(cfgs["extent"]), "--out", str(w / "ext-run")],
             says="grid.extent_m must be > 0 and finite", keep=[clip]),
        Case(val, "--baseline-m inf", [*runv, "--baseline-m", "inf"], rc=2,
             says="--baseline-m must be a finite number > 0, got inf"),
        Case(val, "--threads -1", [*runv, "--threads", "-1"], rc=2,
             says="--threads must be a whole number in [1, 1024], got -1"),
        Case(val, "--wind-ned nan,0,0", [*runv, "--wind-ned", "nan,0,0"], rc=2,
             says="--wind-ned must be three finite numbers"),
        Case(val, "a scenario with heading_deg: .nan (sim clip)",
             ["sim", "clip", "--scenario", str(scen), "--out", str(w / "nan-clip")],
             says="heading_deg must be in [-360, 360], got nan", keep=[scen]),
        Case(val, "0.001 kt with --max-frames 3 finishes fast (sim clip)",
             ["sim", "clip", "--speed-kt", "0.001", "--max-frames", "3", "--size", "64x48",
              "--workers", "1", "--out", str(w / "crawl")], rc=0, says="wrote 3 frames"),
        Case(val, "0.001 kt without --max-frames: the 10^9-frame clip refused",
             ["sim", "clip", "--speed-kt", "0.001", "--size", "64x48", "--workers", "1",
              "--out", str(w / "crawl-all")], says="set max_frames"),
        Case(val, "bag metadata lever_arm_body: [a, b, c] (data import-bag)",
             ["data", "import-bag", str(meta["lever"]), "--out", str(w / "lever-clip")],
             says="skysense.clip.lever_arm_body must be three numbers", keep=[meta["lever"]]),
        Case(val, "bag metadata time_origin_ns: abc (data import-bag)",
             ["data", "import-bag", str(meta["origin"]), "--out", str(w / "origin-clip")],
             says="skysense.time_origin_ns must be a whole number", keep=[meta["origin"]]),
    ]

    # -- readings (4) --
    rd = "readings"
    truth = np.zeros((48, 64), np.uint8)
    truth[10:30, 13:41] = 255  # 20 x 28 = 560 px, off the 8 x 8 JPEG grid
    jpeg_png = w / "mask.png"
    jpeg_png.write_bytes(cv2.imencode(".jpg", truth, [cv2.IMWRITE_JPEG_QUALITY, 75])[1].tobytes())
    code = ("import cv2, numpy as np; from skysense.formats.images import read_mask; "
            f"p = {str(jpeg_png)!r}; raw = np.count_nonzero(cv2.imread(p, 0)); "
            "n = int(read_mask(p).sum()); "
            "print(f'read_mask: {n} cloud px (truth 560; nonzero rule {raw})'); "
            "assert n == 560")
    weights = w / "random.pt"
    weights.write_bytes(bytes([0x3F, 0xA1]) + np.random.default_rng(0).bytes(510))
    broken = w / "bag-broken"
    shutil.copytree(bag, broken)
    lines = (broken / "metadata.yaml").read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("message_count:"))
    lines[at] = lines[at].replace(": ", ": [", 1)  # an unclosed flow sequence
    (broken / "metadata.yaml").write_text("\n".join(lines) + "\n")
    bad_ds = w / "ds-bad"
    shutil.copytree(ds, bad_ds)
    sorted((bad_ds / "train" / "masks").iterdir())[0].write_bytes(b"not a png")
    out += [
        Case(rd, "a JPEG mask under a .png name reads the right pixel count",
             ["--py", code], rc=0, says="read_mask: 560 cloud px", keep=[jpeg_png]),
        Case(rd, "random bytes to export --weights",
             ["export", "--weights", str(weights), "--out", str(w / "m.onnx")],
             says="not a skysense checkpoint", keep=[weights]),
        Case(rd, "a broken bag metadata.yaml (data import-bag)",
             ["data", "import-bag", str(broken), "--out", str(w / "broken-clip")],
             says="not valid YAML", keep=[broken]),
        Case(rd, "data check problems on stderr", ["data", "check", str(bad_ds)],
             says="cannot decode image", problems=True, keep=[bad_ds]),
    ]
    return out


# ----------------------------------------------------------------------------------------------
# running and judging


def snapshot(root: Path) -> dict[str, str]:
    if root.is_file():
        return {".": hashlib.sha256(root.read_bytes()).hexdigest()}
    return {str(q.relative_to(root)): hashlib.sha256(q.read_bytes()).hexdigest()
            for q in sorted(root.rglob("*")) if q.is_file()}


def leftovers(w: Path) -> list[str]:
    hidden = re.compile(r"\.(?P<name>.+)\.[0-9a-f]{12}(?:\.[^./]+)?")  # core.files' temp names
    return sorted(str(q.relative_to(w)) for q in w.rglob(".*")
                  if ".staging-" in q.name or q.name.endswith((".tmp", ".partial"))
                  or hidden.fullmatch(q.name))


def judge(c: Case, lines: list[str], stdout: str, rc: int | None, hung: bool,
          timeout: float) -> list[str]:
    """What is wrong with the exit code and the words of one case (empty: nothing)."""
    why = []
    if hung:
        why.append(f"hung > {timeout:.0f} s")
    if rc != c.rc:
        why.append(f"exit {rc}")
    if c.rc == 0:
        if lines:
            why.append("stderr not empty")
        if c.says not in stdout:
            why.append("words missing")
    elif c.problems:  # problem lines, then "N problem(s) in ..." or a like summary
        if len(lines) < 2 or "problem" not in lines[-1]:
            why.append("no summary line")
        if stdout.strip():
            why.append("stdout not empty")
        if not any(c.says in ln for ln in lines):
            why.append("words missing")
    else:
        if len(lines) != 1 or not lines[0].startswith("error:"):
            why.append(f"{len(lines)} stderr lines")
        if c.says not in (lines[0] if lines else ""):
            why.append("words missing")
    return why


def try_case(c: Case, w: Path, timeout: float) -> dict:
    row = {"group": c.group, "case": c.name,
           "command": " ".join(["skysense", *c.argv] if c.argv[0] != "--py" else ["python -c"]),
           "expected_rc": c.rc}
    if c.skipped:
        return {**row, "verdict": c.skipped}
    before = {str(k): snapshot(k) for k in c.keep}
    hwm = w / ".hwm"
    hwm.unlink(missing_ok=True)
    env = {k: v for k, v in os.environ.items() if not k.startswith("SKYSENSE_MAX_")}
    env.update(NO_ALBUMENTATIONS_UPDATE="1", BENCH_HWM=str(hwm))
    t0 = time.perf_counter()
    # its own session, so that a timeout ends its workers too (a campaign's, a sim's)
    proc = subprocess.Popen([*c.prefix, sys.executable, "-c", LAUNCHER, *c.argv], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=w,
                            start_new_session=True)
    try:
        so, se = proc.communicate(timeout=timeout)
        rc, hung = proc.returncode, False
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        so, se = proc.communicate()
        rc, hung = None, True
    wall = time.perf_counter() - t0
    rss = int(hwm.read_text()) / 1024 if hwm.exists() else None
    lines = se.splitlines()
    intact = all(snapshot(Path(k)) == v for k, v in before.items())
    left = leftovers(w)
    row.update(rc=rc, stderr_lines=len(lines), first=lines[0] if lines else "",
               stdout=so[-2000:], stderr=se[-4000:], traceback="Traceback" in se,
               peak_mb=rss, wall_s=round(wall, 2), intact=intact, leftovers=left)
    why = judge(c, lines, so, rc, hung, timeout)
    if row["traceback"]:
        why.append("traceback")
    if rss is None or rss >= RSS_LIMIT_MB:
        why.append(f"peak RSS {rss}")
    if not intact:
        why.append("earlier output changed")
    if left:
        why.append(f"left {left}")
    row["verdict"] = "PASS" if not why else "FAIL: " + ", ".join(why)
    return row


def table(rows: list[dict]) -> str:
    def cut(s: str, n: int) -> str:
        s = s.replace("|", "\\|")
        return s if len(s) <= n else s[: n - 1] + "…"

    out = ["| # | group | case | command | exit | stderr lines | first line | peak MB | wall s "
           "| verdict |", "|---|---|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        if "rc" not in r:
            out.append(f"| {i} | {r['group']} | {r['case']} | `{cut(r['command'], 60)}` "
                       f"| | | | | | {r['verdict']} |")
            continue
        first = r["first"] or (r["stdout"].strip().splitlines() or [""])[-1]
        mb = "?" if r["peak_mb"] is None else f"{r['peak_mb']:.0f}"
        out.append(f"| {i} | {r['group']} | {r['case']} | `{cut(r['command'], 60)}` | {r['rc']} "
                   f"| {r['stderr_lines']} | {cut(first, 110)} | {mb} | {r['wall_s']:.1f} "
                   f"| {r['verdict']} |")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("bench-out/faults"),
                    help="folder for faults.md and faults.json")
    ap.add_argument("--timeout", type=float, default=60.0, help="seconds a case may take")
    ap.add_argument("--only", default="", help="comma-separated groups: filesystem, memory, "
                    "values, readings [default: all]")
    args = ap.parse_args()
    os.environ["NO_ALBUMENTATIONS_UPDATE"] = "1"
    from skysense.cli import main as skysense

    groups = {g for g in args.only.split(",") if g}
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="bench-faults-") as tmp, \
            contextlib.ExitStack() as stack:
        w = Path(tmp)
        inputs = build(skysense, w)
        todo = [c for c in cases(skysense, w, inputs, stack) if not groups or c.group in groups]
        rows = []
        for c in todo:
            rows.append(try_case(c, w, args.timeout))
            print(f"{rows[-1]['verdict']:6.6} {c.name}", file=sys.stderr, flush=True)
        (w / "locked").chmod(0o755)
    text = table(rows)
    passed = sum(r["verdict"] == "PASS" for r in rows)
    summary = (f"{passed} of {len(rows)} cases PASS ({sum('skipped' in r['verdict'] for r in rows)}"
               f" skipped), {time.perf_counter() - t0:.0f} s in all")
    print(text + "\n\n" + summary)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "faults.md").write_text(text + "\n\n" + summary + "\n")
    (args.out / "faults.json").write_text(json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
