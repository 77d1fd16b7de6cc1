"""Exact resume (2 epochs == 1 + resume + 1, bit for bit) and the NaN-loss stop."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from skysense.training import loss as loss_module
from skysense.training.checkpoint import load_checkpoint, load_model
from skysense.training.config import load_train_config
from skysense.training.trainer import TrainingDiverged, train

CI = Path(__file__).resolve().parents[2] / "configs" / "train" / "ci.yaml"


@pytest.fixture()
def deterministic():
    before = torch.are_deterministic_algorithms_enabled()
    torch.use_deterministic_algorithms(True)
    yield
    torch.use_deterministic_algorithms(before)


def _cfg(**extra):
    # 8 images, batch 4: two steps per epoch, kept tiny because the test trains four epochs
    values = {
        "epochs": 2,
        "max_images": 8,
        "batch": 4,
        "max_val_images": 2,
        "plot_samples": 0,
        **extra,
    }
    return load_train_config(CI, overrides=values)


def test_resume_continues_exactly(toy_rgb: Path, tmp_path: Path, deterministic: None) -> None:
    straight = train(_cfg(), data=toy_rgb, out=tmp_path / "a", show_progress=False)
    first = train(
        _cfg(), data=toy_rgb, out=tmp_path / "b", show_progress=False, stop_after_epochs=1
    )
    assert load_checkpoint(first.last)["epoch"] == 1
    resumed = train(_cfg(), data=toy_rgb, out=tmp_path / "b", show_progress=False, resume=True)
    a, b = load_checkpoint(straight.last), load_checkpoint(resumed.last)
    assert a["epoch"] == b["epoch"] == 2
    for part in ("model", "ema"):
        assert a[part].keys() == b[part].keys()
        for k in a[part]:
            assert torch.equal(a[part][k], b[part][k]), f"{part}.{k} differs after resume"
    assert a["optimizer"]["state"].keys() == b["optimizer"]["state"].keys()
    assert all(
        torch.equal(a["optimizer"]["state"][i]["exp_avg"], b["optimizer"]["state"][i]["exp_avg"])
        for i in a["optimizer"]["state"]
    )
    assert a["scheduler"]["last_epoch"] == b["scheduler"]["last_epoch"]
    assert a["ema_updates"] == b["ema_updates"]
    # the metrics of the last epoch agree too (same EMA weights, same validation)
    assert a["metrics"]["mAP50"] == b["metrics"]["mAP50"]
    # a resumed-then-finished run has the full history
    assert [r["epoch"] for r in b["history"]] == [1, 2]


def test_nan_loss_stops_naming_the_step_and_keeps_the_last_checkpoint(
    toy_rgb: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    real = loss_module.SegmentationLoss.__call__
    calls = {"n": 0}

    def poisoned(self, raw, targets):
        calls["n"] += 1
        total, terms = real(self, raw, targets)
        if calls["n"] == 4:  # epoch 2, step 2 (2 steps per epoch)
            total = total * float("nan")
        return total, terms

    monkeypatch.setattr(loss_module.SegmentationLoss, "__call__", poisoned)
    with pytest.raises(TrainingDiverged, match=r"epoch 2, step 2 of 2.*last good checkpoint"):
        train(_cfg(), data=toy_rgb, out=tmp_path / "run", show_progress=False)
    assert load_checkpoint(tmp_path / "run" / "last.pt")["epoch"] == 1
    model = load_model(tmp_path / "run" / "last.pt")
    assert all(torch.isfinite(p).all() for p in model.parameters())


def test_weights_start_a_fine_tune_from_a_checkpoint(toy_rgb: Path, tmp_path: Path) -> None:
    """``weights`` loads the checkpoint's EMA weights into a new run (epoch 1, new optimizer).

    With lr0 = 1e-30 (AdamW's decay is scaled by the lr too) nothing trains, so the run's
    parameters must be the checkpoint's EMA parameters; BN statistics still move.
    """
    from skysense.cli import main

    base = train(_cfg(epochs=1), data=toy_rgb, out=tmp_path / "base", show_progress=False)
    src = load_checkpoint(base.last)
    tuned = train(_cfg(epochs=1, lr0=1e-30, weights=str(base.last)), data=toy_rgb,
                  out=tmp_path / "tuned", show_progress=False)
    got = load_checkpoint(tuned.last)
    params = [k for k in src["ema"] if not k.endswith(("running_mean", "running_var", "tracked"))]
    same = [torch.allclose(got["model"][k], src["ema"][k], rtol=0, atol=1e-20) for k in params]
    assert params and all(same)
    assert got["epoch"] == 1 and got["init_weights"]["source"] == "checkpoint"
    fresh = train(_cfg(epochs=1, lr0=1e-30), data=toy_rgb, out=tmp_path / "fresh",
                  show_progress=False)
    other = load_checkpoint(fresh.last)["model"]
    assert not all(torch.allclose(other[k], src["ema"][k], rtol=0, atol=1e-3) for k in params)
    # another network than the checkpoint's: one clear line, exit 1
    args = ["train", "--config", str(CI), "--data", str(toy_rgb), "--epochs", "1",
            "--model", "lite0", "--weights", str(base.last), "--out", str(tmp_path / "bad")]
    assert main(args) == 1
