"""``skysense train``: train a cloud segmenter (YOLOv8-seg-compatible head) on the CPU or GPU."""

from __future__ import annotations

import click

from skysense.commands._common import COUNT


@click.command("train")
@click.option(
    "--config",
    "config_path",
    type=click.Path(dir_okay=False),
    default="configs/train/cpu_small.yaml",
    show_default=True,
    help="Training recipe (configs/train/*.yaml).",
)
@click.option(
    "--data",
    type=click.Path(),
    default=None,
    help="Dataset folder or dataset yaml (overrides the recipe's).",
)
@click.option(
    "--epochs", type=COUNT, default=None, help="Override the recipe's epochs."
)
@click.option(
    "--out",
    type=click.Path(file_okay=False),
    default=None,
    help="Run folder (overrides the recipe's).",
)
@click.option(
    "--model",
    default=None,
    help="Model name (configs/model/NAME.yaml: n, s, lite0) or yaml; overrides the recipe's.",
)
@click.option("--resume", is_flag=True, help="Continue the run in --out from its last.pt, exactly.")
@click.option(
    "--weights",
    type=click.Path(dir_okay=False),
    default=None,
    help="Start from this checkpoint's weights (a fine-tune: not its optimizer or epoch).",
)
def train(
    config_path: str,
    data: str | None,
    epochs: int | None,
    out: str | None,
    model: str | None,
    resume: bool,
    weights: str | None,
) -> None:
    """Train a segmenter and write last.pt, best.pt, results.csv and plots/ in the run folder.

    \b
    Examples:
      skysense sim dataset --out synth --n 200 --size 640x480 --seed 1
      skysense train --config configs/train/cpu_small.yaml --data synth --out runs/synth
      skysense train --config configs/train/cpu_small.yaml --data synth --out runs/synth --resume
      skysense train --model lite0 --data synth --out runs/lite0     # ImageNet encoder
      skysense train --model lite0 --data real --weights runs/lite0/last.pt --out runs/ft
      torchrun --nproc_per_node 2 -m skysense.cli train --config configs/train/ci.yaml --data synth

    \b
    The dataset must pass 'skysense data check'. Checkpoints are written atomically after
    every epoch; --resume continues with the same recipe (a checkpoint of another model
    config is refused).
    """
    from skysense.core.optional import require

    require("torch", "training")  # one line naming the extra, not a traceback
    from skysense.training.config import load_train_config
    from skysense.training.trainer import train as run_training

    over = {k: v for k, v in (("model", model), ("weights", weights)) if v}
    cfg = load_train_config(config_path, overrides=over or None)
    result = run_training(cfg, data=data, out=out, epochs=epochs, resume=resume)
    if result.history:
        last = result.history[-1]
        click.echo(
            f"{result.run_dir}: epoch {int(last['epoch'])}, mask mAP50 {last['val/mAP50']:.3f}, "
            f"mAP50-95 {last['val/mAP50_95']:.3f}; best: {result.best}",
            err=False,
        )
