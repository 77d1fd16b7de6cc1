"""Named styles of the still renderer: which cloud looks, grounds, scene and sensor effects.

Domain randomization: a segmenter trained on one look of the world learns that look, not
clouds. A *style selection* names what a dataset's images are drawn from, in three kinds:

* a **cloud style** (exactly one per image, balanced over the selected ones): the cloud
  appearance model, i.e. shapes, shading, texture and the light that defines it;
* a **ground** (exactly one per image, balanced): what lies below;
* **effects** (each selected one is drawn independently per image): the sun over the whole
  sky, horizon roll, and photometric sensor effects after rendering.

Names are one explicit table (``STYLE_INFO``); groups (``clouds``, ``grounds``, ``scene``,
``sensor``, ``all``) expand to their members. The default selection, ``cumulus`` alone,
renders exactly what the renderer rendered before styles existed.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from skysense.core.checks import checked
from skysense.core.errors import ConfigError

#: name -> (kind, one-line description); kinds are "cloud", "ground" and "effect"
STYLE_INFO: dict[str, tuple[str, str]] = {
    "cumulus": ("cloud", "the original look: lumpy ellipsoid cumulus, stratocumulus, cirrus"),
    "puffy": ("cloud", "sphere-union cumulus, hemisphere-lit, fine cauliflower texture"),
    "backlit": ("cloud", "dark cumulus against a low sun behind them, bright silver linings"),
    "towering": ("cloud", "towering cumulus and cumulonimbus columns, some with anvils"),
    "stratocumulus": ("cloud", "a broken stratocumulus layer above or below the camera"),
    "skyphoto": ("cloud", "sky-only photographs: fractal cloud layers, deep blue skies, a camera's "
                 "tone curve (no ground: grounds, sun and roll do not apply)"),
    "farmland": ("ground", "fields, forest, towns and lakes (the original ground)"),
    "sea": ("ground", "open sea with sky reflection, sun glint, whitecaps and islands"),
    "snow": ("ground", "snowfields with drifts, rock outcrops, dark forest, frozen lakes"),
    "mountains": ("ground", "ridged mountains: shaded relief, rock, valleys and snow caps"),
    "city": ("ground", "a street grid of roofs, roads and parks"),
    "sun": ("effect", "sun anywhere in the sky (often near the view), not the style's range"),
    "roll": ("effect", "horizon roll: camera roll about the line of sight up to ±45°"),
    "exposure": ("effect", "exposure error, 0.45x to 2x (linear gain)"),
    "whitebalance": ("effect", "white-balance error (red and blue gains)"),
    "vignette": ("effect", "lens vignetting (corner falloff 15-55 %)"),
    "blur": ("effect", "defocus blur (Gaussian, sigma 0.5-2 px)"),
    "motion": ("effect", "motion blur (a line kernel of 3-15 px)"),
    "noise": ("effect", "sensor noise (shot and read noise)"),
    "jpeg": ("effect", "JPEG compression artefacts (quality 20-85), still saved as PNG"),
}
CLOUD_STYLES = tuple(k for k, (kind, _) in STYLE_INFO.items() if kind == "cloud")
GROUNDS = tuple(k for k, (kind, _) in STYLE_INFO.items() if kind == "ground")
SENSOR_EFFECTS = ("exposure", "whitebalance", "vignette", "blur", "motion", "noise", "jpeg")
SCENE_EFFECTS = ("sun", "roll")
#: group name -> members; a group may be used wherever a name may
GROUPS: dict[str, tuple[str, ...]] = {
    "clouds": CLOUD_STYLES,
    "grounds": GROUNDS,
    "scene": SCENE_EFFECTS + GROUNDS,
    "sensor": SENSOR_EFFECTS,
    "all": tuple(STYLE_INFO),
}
DEFAULT_CLOUD = "cumulus"
DEFAULT_GROUND = "farmland"


@dataclass(frozen=True)
class StyleSet:
    """A parsed selection: the cloud styles, grounds and effects images are drawn from.

    Attributes:
        clouds: cloud styles, in table order (never empty; ``("cumulus",)`` by default).
        grounds: grounds, in table order (never empty; ``("farmland",)`` by default).
        effects: scene and sensor effects, in table order (may be empty).
    """

    clouds: tuple[str, ...] = (DEFAULT_CLOUD,)
    grounds: tuple[str, ...] = (DEFAULT_GROUND,)
    effects: tuple[str, ...] = ()

    @property
    def names(self) -> str:
        """The selection as a ``--styles`` value (parses back to an equal StyleSet)."""
        return ",".join(self.clouds + self.grounds + self.effects)

    @property
    def is_default(self) -> bool:
        """Whether this is the renderer's original look (cumulus over farmland, no effects)."""
        return self == StyleSet()


def _unknown(name: str, option: str) -> ConfigError:
    choices = list(STYLE_INFO) + list(GROUPS)
    near = difflib.get_close_matches(name, choices, n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    return ConfigError(
        f"{option}: unknown style {name!r}{hint}; choose from {', '.join(STYLE_INFO)} "
        f"or a group: {', '.join(GROUPS)}"
    )


def parse_styles(text: str | Iterable[str] | StyleSet | None, option: str = "--styles") -> StyleSet:
    """Parse ``"puffy,sea,noise"`` (or a list of names, or None for the default).

    Groups expand to their members; duplicates are ignored. Without a cloud style the images
    get ``cumulus``, without a ground ``farmland``.

    Raises:
        ConfigError: an unknown name (named in the message, with the nearest valid one), or
            an empty selection.
    """
    if text is None:
        return StyleSet()
    if isinstance(text, StyleSet):
        return text
    parts = text.split(",") if isinstance(text, str) else list(text)
    names: set[str] = set()
    for raw in parts:
        name = str(raw).strip().lower()
        if not name:
            continue
        if name in GROUPS:
            names.update(GROUPS[name])
        elif name in STYLE_INFO:
            names.add(name)
        else:
            raise _unknown(name, option)
    if not names:
        raise ConfigError(f"{option}: no style named; choose from {', '.join(STYLE_INFO)}")

    def pick(kind: str) -> tuple[str, ...]:
        return tuple(k for k, (kd, _) in STYLE_INFO.items() if kd == kind and k in names)

    return StyleSet(
        pick("cloud") or (DEFAULT_CLOUD,), pick("ground") or (DEFAULT_GROUND,), pick("effect")
    )


def hold_out(styles: StyleSet | str, name: str) -> tuple[StyleSet, StyleSet]:
    """Train and validation selections for a leave-one-style-out benchmark.

    A held-out cloud style or ground leaves the training selection and is the only one of
    its kind in validation (everything else stays as selected); a held-out effect is off in
    training and on in validation.

    Example::

        train, val = hold_out("all", "towering")
        render_dataset("loso-towering", 1300, styles=train, val_styles=val)

    Raises:
        ConfigError: the name is unknown, not in the selection, or the only one of its kind.
    """
    sel = parse_styles(styles)
    key = name.strip().lower()
    if key not in STYLE_INFO:
        raise _unknown(key, "--hold-out")
    kind = STYLE_INFO[key][0]
    field = {"cloud": "clouds", "ground": "grounds", "effect": "effects"}[kind]
    members: tuple[str, ...] = getattr(sel, field)
    if key not in members:
        raise ConfigError(f"--hold-out: {key!r} is not among the selected styles {sel.names}")
    rest = tuple(m for m in members if m != key)
    if kind != "effect" and not rest:
        raise ConfigError(
            f"--hold-out: {key!r} is the only {kind} style selected; training would have none"
        )
    train = StyleSet(**{**_fields(sel), field: rest})
    val = StyleSet(**{**_fields(sel), field: members if kind == "effect" else (key,)})
    return train, val


def _fields(s: StyleSet) -> dict[str, tuple[str, ...]]:
    return {"clouds": s.clouds, "grounds": s.grounds, "effects": s.effects}


@dataclass(frozen=True)
@checked("recipe")
class Recipe:
    """What one image is drawn from: its cloud style, ground and selected effects.

    Whether each selected sensor effect is applied, and how strongly, is drawn when the image
    is rendered (from the image's own seed), so a recipe is small and fixed before rendering.
    """

    cloud: str = DEFAULT_CLOUD
    ground: str = DEFAULT_GROUND
    effects: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        # the types are checked by @checked; which names are styles of which kind is this rule
        for name, kind in [(self.cloud, "cloud"), (self.ground, "ground")] + [
            (e, "effect") for e in self.effects
        ]:
            if STYLE_INFO.get(name, ("",))[0] != kind:
                article = "an" if kind == "effect" else "a"
                raise ConfigError(f"{name!r} is not {article} {kind} style (skysense sim styles)")

    @property
    def is_default(self) -> bool:
        """The original renderer's recipe: no component changes a single draw or pixel."""
        return self == Recipe()


def plan_recipes(splits: list[str], train: StyleSet, val: StyleSet, seed: int) -> list[Recipe]:
    """One recipe per image: cloud style and ground balanced within each split.

    Within a split, image k of a seeded permutation gets cloud style ``k mod n_styles`` (and,
    with an independent permutation, ground ``k mod n_grounds``), so each style has the same
    number of images (±1) and scores per style compare like with like.
    """
    recipes = [Recipe()] * len(splits)
    for code, (split, sel) in enumerate((("train", train), ("val", val))):
        idx = np.array([i for i, s in enumerate(splits) if s == split], dtype=int)
        if len(idx) == 0:
            continue
        rng = np.random.default_rng([seed, 2**31 - 2, code])
        by_cloud = idx[rng.permutation(len(idx))]
        by_ground = idx[rng.permutation(len(idx))]
        cloud = {int(i): sel.clouds[k % len(sel.clouds)] for k, i in enumerate(by_cloud)}
        ground = {int(i): sel.grounds[k % len(sel.grounds)] for k, i in enumerate(by_ground)}
        for i in idx:
            recipes[int(i)] = Recipe(cloud[int(i)], ground[int(i)], sel.effects)
    return recipes


def describe_styles() -> list[str]:
    """``name  kind  description`` lines for ``skysense sim styles`` and the docs."""
    lines = [f"{n:<14} {kind:<7} {desc}" for n, (kind, desc) in STYLE_INFO.items()]
    lines += [f"{g:<14} group   {', '.join(m)}" for g, m in GROUPS.items()]
    return lines
