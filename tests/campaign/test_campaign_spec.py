"""The campaign file: its product, its names, its groups, and one clear line for each mistake."""

from __future__ import annotations

from pathlib import Path

import pytest

from skysense.campaign import load_campaign
from skysense.campaign.expand import clip_labels
from skysense.cli import main
from skysense.core.errors import ConfigError


def _clip(path: Path) -> Path:
    path.mkdir(parents=True)
    (path / "clip.yaml").write_text("format: skysense-clip/1\n")
    return path


@pytest.fixture()
def tree(tmp_path: Path) -> Path:
    for k in range(2):
        _clip(tmp_path / "flights" / f"f{k}")
    (tmp_path / "flights" / "notes").mkdir()  # no clip.yaml: a glob leaves it out
    (tmp_path / "m.onnx").write_bytes(b"not really a model")
    return tmp_path


def _write(tree: Path, text: str) -> Path:
    p = tree / "c.yaml"
    p.write_text(text)
    return p


def test_the_runs_are_the_product_with_readable_names(tree: Path):
    camp = load_campaign(_write(tree, """
clips: [flights/*]
configs: [paper, {config: default, label: nomerge, overrides: {filters.merge_duplicates_px: 0.0}}]
overrides: [{sampling.baseline_m: 50}, {label: far, sampling.baseline_m: 200}]
models: [truth, m.onnx]
seeds: [0, 1]
"""))
    assert camp.name == "c" and len(camp.runs) == 2 * 2 * 2 * 2 * 2
    names = [r.name for r in camp.runs]
    assert names[0] == "f0__paper__baseline_m50__truth__s0"
    assert "f1__nomerge__far__m__s1" in names
    run = next(r for r in camp.runs if r.name == "f1__nomerge__far__m__s1")
    assert run.model == str((tree / "m.onnx").resolve()) and run.clip.endswith("flights/f1")
    cfg = camp.configs[run.name]
    assert cfg.sampling.baseline_m == 200 and cfg.filters.merge_duplicates_px == 0.0
    assert camp.options.threads == 1 and camp.options.report is True


def test_groups_are_a_union_that_inherits_the_top_level(tree: Path):
    camp = load_campaign(_write(tree, """
clips: [flights/f0]
models: [truth]
groups:
  - {configs: [paper, default]}
  - {configs: [default], seeds: [3], clips: [flights/*]}
"""))
    assert [r.name for r in camp.runs] == [
        "f0__paper__truth__s0", "f0__default__truth__s0",
        "f0__default__truth__s3", "f1__default__truth__s3"]


def test_command_line_axes_replace_the_files(tree: Path, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(tree)
    camp = load_campaign(_write(tree, "clips: [flights/*]\nmodels: [m.onnx]\n"),
                         {"clips": ("flights/f1",), "models": ("truth",), "seeds": (7,)})
    assert [r.name for r in camp.runs] == ["f1__default__truth__s7"]


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("clip: [flights/*]\n", ["unknown key 'clip'", "did you mean 'clips'"]),
        ("clips: [nowhere/*]\n", ["clips[0]", "matches no clip folder"]),
        ("clips: [flights/f9]\n", ["clips[0]", "not found"]),
        ("clips: [flights/*]\nmodels: [gone.onnx]\n", ["models[0]", "not found"]),
        ("clips: [flights/*]\noverrides: [{sampling.baselin_m: 5}]\n", ["baselin_m"]),
        ("clips: [flights/*]\noverrides: [{baseline_m: 5}]\n", ["not a dotted config key"]),
        ("clips: [flights/*]\nconfigs: [nonesuch]\n", ["nonesuch", "not found"]),
        ("clips: []\n", ["'clips' is empty"]),
        ("clips: [flights/*]\nthreads: 0\n", ["'threads' must be at least 1"]),
        ("clips: [flights/*]\nconfigs: [{config: default, label: x, overrides: "
         "{grid.cell_m: 100.0}}, {config: default, label: x}]\n", ["get the folder name"]),
    ],
)
def test_mistakes_are_one_clear_line_naming_the_file(tree: Path, text: str, words: list[str]):
    path = _write(tree, text)
    with pytest.raises(ConfigError) as err:
        load_campaign(path)
    msg = str(err.value)
    assert str(path) in msg and "\n" not in msg
    for w in words:
        assert w in msg


def test_the_command_exits_1_with_one_line(tree: Path, capsys: pytest.CaptureFixture):
    path = _write(tree, "clips: [flights/*]\nseed: [1]\n")
    assert main(["campaign", str(path), "--out", str(tree / "out")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "did you mean 'seeds'" in err[0]
    assert main(["campaign", "--out", str(tree / "out")]) == 2  # nothing to run: usage


def test_dry_run_lists_the_runs_and_runs_nothing(tree: Path, capsys: pytest.CaptureFixture):
    path = _write(tree, "clips: [flights/*]\nmodels: [truth]\nconfigs: [paper, default]\n")
    assert main(["campaign", str(path), "--out", str(tree / "out"), "--dry-run"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "4 runs, 4 to run" and out[0] == "run   f0__paper__truth__s0"
    assert not (tree / "out").exists()


def test_clips_with_one_name_are_told_apart_by_their_parents(tmp_path: Path):
    a, b, c = tmp_path / "d1" / "cam0", tmp_path / "d2" / "cam0", tmp_path / "d2" / "cam1"
    assert clip_labels([a, b, c]) == {a: "d1-cam0", b: "d2-cam0", c: "cam1"}
