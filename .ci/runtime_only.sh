#!/usr/bin/env bash
# The runtime alone: `pip install skysense` (no extras) into a venv of its own, with torch
# unimportable, then the commands an on-board computer runs: data check, segment, run.
#
# The venv installs skysense's wheel and the runtime dependencies pyproject.toml declares,
# from pip's local cache and indexes (no --system-site-packages, nothing borrowed from .venv).
# Under CI (CI=true) it is created afresh every time; locally it is reused while the
# declared dependencies are unchanged (a hash of them is its stamp) and skysense itself is
# reinstalled. tests/no_torch/sitecustomize.py makes `import torch` fail even if some
# dependency ever pulled torch in.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
PYTHON=${PYTHON:-python3}
VENV=${RUNTIME_VENV:-$ROOT/.venv-runtime}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
BUILD_PY=${BUILD_PY:-$ROOT/.venv/bin/python}

deps_hash=$("$PYTHON" - <<'PY'
import hashlib, tomllib
deps = tomllib.load(open("pyproject.toml", "rb"))["project"]["dependencies"]
print(hashlib.sha256("\n".join(sorted(deps)).encode()).hexdigest()[:16])
PY
)
if [[ "${CI:-}" == "true" || ! -f "$VENV/.deps-$deps_hash" ]]; then
    rm -rf "$VENV"
    "$PYTHON" -m venv "$VENV"
    fresh=1
else
    fresh=0
fi
"$BUILD_PY" -m pip wheel --quiet --no-deps --no-build-isolation -w "$WORK/dist" . 2>/dev/null
quiet_pip() {  # pip's notes about index folders this machine lacks are noise here
    "$VENV/bin/pip" "$@" 2> >(grep -v "is ignored: it is neither a file nor a directory" >&2)
}
if [[ $fresh == 1 ]]; then
    quiet_pip install --quiet --disable-pip-version-check "$WORK"/dist/skysense-*.whl
    touch "$VENV/.deps-$deps_hash"
else
    quiet_pip install --quiet --disable-pip-version-check --no-deps --force-reinstall \
        "$WORK"/dist/skysense-*.whl
fi
"$VENV/bin/pip" check --disable-pip-version-check >/dev/null

export PYTHONPATH="$ROOT/tests/no_torch" SKYSENSE_PROGRESS=0
unset ORT_DISABLE_TELEMETRY
cd "$WORK"   # not the checkout: only the installed package is importable
PY="$VENV/bin/python"
SK="$VENV/bin/skysense"
if "$PY" -c "import torch" 2>/dev/null; then
    echo "runtime-only: torch is importable in $VENV" >&2; exit 1
fi
"$PY" - <<'PY'
import importlib.metadata as md, sys
installed = {d.metadata["Name"].lower() for d in md.distributions()}
bad = installed & {"torch", "torchvision", "segmentation-models-pytorch", "kornia",
                   "albumentations", "ultralytics", "onnx"}
sys.exit(f"runtime-only: the runtime install pulled in {sorted(bad)}" if bad else 0)
PY
"$SK" sim clip --out clip --size 160x120 --max-frames 8 --workers 1 >/dev/null
"$SK" data check clip >/dev/null
"$SK" segment --model "$("$PY" -c 'from skysense.core.paths import shipped_model as s; print(s())')" \
    clip/frames/000000.png --out seg >/dev/null
test -s seg/detections.csv
"$SK" run --clip clip --out run --baseline-m 20 >/dev/null 2>&1
test -s run/metrics.json && test -s run/report.html
"$PY" -m skysense train --data clip 2>err.txt && exit 1
grep -q "pip install 'skysense\[train\]'" err.txt
echo "runtime-only install: data check, segment and run work without torch"
