"""The ``skyphoto`` cloud style: sky-only views of fractal cloud layers, rendered as a camera would.

Why a second renderer: the 3D looks (``looks.py``) are unions of ellipsoids and spheres with
hard silhouettes, grey mottling and pale skies, and a segmenter trained on them learnt "a
bright blob on a darker background" more than clouds (issue 23: a quarter of the cloud pixels
found on real sky photographs). Real sky photographs show fractal, wispy edges, thin veils,
overcast decks and deep blue skies with a gradient. This style draws those, cheaply:

* **view**: the camera pitched up so that the whole frame is above the horizon (as a ground
  camera, a whole-sky imager's patch or a gimbal looking up sees), any roll about the axis;
* **sky**: the Perez et al. (1993) all-weather luminance distribution with Preetham et al.'s
  (1999) clear-sky coefficients for a turbidity drawn per image, a blue zenith paling to the
  horizon and whitening about the sun;
* **clouds**: one to three horizontal layers. A pixel's ray meets a layer's plane at a point
  whose horizontal coordinates index a periodic fractal (fBm) thickness field, domain-warped,
  stretched for cirrus. The optical depth along the ray is the thickness times the slant factor
  ``1 / sin(elevation)``, so clouds crowd and thicken towards the horizon as in photographs;
* **light**: diffuse transmission through the layer ``1 / (1 + 0.75 (1 - g) tau)`` (two-stream),
  single forward scattering with a Henyey-Greenstein phase (g = 0.75: silver linings on thin
  cloud near the sun), relief from the thickness gradient towards the sun (self-shadowing), a
  blue skylight fill; each layer composited over what lies behind it,
  ``L = L_behind exp(-tau) + L_cloud``;
* **camera**: exposure, white balance, defocus, a tone curve (gamma or filmic), saturation,
  unsharp masking and JPEG, drawn per image.

The mask is exact and says what it means: cloud where the total optical depth along the pixel's
ray is at least ``MASK_TAU = ln 2``, i.e. where the clouds take at least half of the light from
behind them (``alpha >= CLOUD_ALPHA``, the rule of every other style). Instances are the mask's
8-connected regions (a fractal field has no cloud identities).

Written by hand: no maintained library renders procedural cloud layers into numpy arrays. The
fields are sums of upsampled random lattices (OpenCV's bicubic resize), sampled along the rays
with ``cv2.remap`` and ``BORDER_WRAP``, so an 800x600 image costs a few dozen array passes.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from skysense.geometry import Camera
from skysense.sim.render import CLOUD_ALPHA, RenderResult

#: optical depth at which a ray counts as cloud: opacity 1 - exp(-tau) reaches CLOUD_ALPHA
MASK_TAU = float(-np.log(1.0 - CLOUD_ALPHA))
#: the lowest elevation any pixel may look at (degrees): no horizon, no ground
MIN_ELEVATION_DEG = 6.0
#: side of the periodic noise textures, pixels
TEXTURE_PX = 512
#: Henyey-Greenstein asymmetry of cloud droplets' forward scattering
HG_G = 0.75

_SUN_RGB = np.array([1.0, 0.97, 0.92], np.float32)  # linear RGB of sunlight


@dataclass(frozen=True)
class SkyView:
    """Where a sky photograph looks: optical axis elevation and azimuth, roll (degrees)."""

    elevation_deg: float
    azimuth_deg: float
    roll_deg: float


def view_rays(camera: Camera, view: SkyView) -> np.ndarray:
    """Unit ray directions of every pixel in a local east-north-up frame, (H, W, 3) float32."""
    e, a, r = np.radians([view.elevation_deg, view.azimuth_deg, view.roll_deg])
    fwd = np.array([np.cos(e) * np.sin(a), np.cos(e) * np.cos(a), np.sin(e)])
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    right, down = right * np.cos(r) + down * np.sin(r), down * np.cos(r) - right * np.sin(r)
    cam = camera.pixel_grid_rays()  # (H, W, 3) OpenCV: x right, y down, z forward
    rays = cam[..., :1] * right + cam[..., 1:2] * down + cam[..., 2:3] * fwd
    rays /= np.linalg.norm(rays, axis=-1, keepdims=True)
    return rays.astype(np.float32)


def sample_view(rng: np.random.Generator, camera: Camera) -> SkyView:
    """A sky-only view: the axis high enough that every corner stays above MIN_ELEVATION_DEG."""
    w, h = camera.width, camera.height
    corners = camera.pixel_rays(np.array([[0, 0], [w, 0], [0, h], [w, h]], float))
    cos_corner = np.min(corners[:, 2] / np.linalg.norm(corners, axis=1))
    half_diag = float(np.degrees(np.arccos(cos_corner)))
    lo = min(MIN_ELEVATION_DEG + half_diag, 88.0)
    return SkyView(
        float(rng.uniform(lo, 88.0)), float(rng.uniform(0.0, 360.0)), float(rng.uniform(0, 360))
    )


def fbm_texture(
    rng: np.random.Generator, persistence: float, base_cells: int = 4, size: int = TEXTURE_PX
) -> np.ndarray:
    """A periodic fractal noise texture (size, size) float32, zero mean, unit deviation.

    Octave k is a (base_cells 2^k)^2 lattice of Gaussian values, wrapped and upsampled
    bicubically, weighted ``persistence^k``: a 1/f-like spectrum whose level sets are fractal.
    """
    out = np.zeros((size, size), np.float32)
    cells, amp = base_cells, 1.0
    while cells <= size // 2:
        lat = rng.standard_normal((cells, cells)).astype(np.float32)
        pad = np.pad(lat, 2, mode="wrap")  # the lattice wraps, so the texture tiles
        scale = size / cells
        big = cv2.resize(pad, None, fx=scale, fy=scale, interpolation=cv2.INTER_CUBIC)
        off = round(2 * scale)
        out += amp * big[off : off + size, off : off + size]
        cells, amp = cells * 2, amp * persistence
    out -= out.mean()
    return out / max(float(out.std()), 1e-6)


def _remap(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The texture at continuous texel coordinates (u, v), tiled."""
    n = tex.shape[0]
    return cv2.remap(
        tex, np.mod(u, n).astype(np.float32), np.mod(v, n).astype(np.float32),
        cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP,
    )


@dataclass(frozen=True)
class Layer:
    """One cloud layer's draws.

    Attributes:
        kind: ``cumulus``, ``stratus`` (broken to overcast deck), ``cirrus`` (wisps) or
            ``veil`` (thin cirrostratus sheet).
        height: the layer's height over the camera, in units of the field's period.
        coverage: share of the field with cloud (before the slant factor).
        tau_max: optical depth of the thickest cloud seen at the zenith.
        persistence: fBm amplitude ratio between octaves (higher: rougher edges).
        stretch: along-wind elongation (1: isotropic).
        angle_deg: the elongation's direction.
        warp: domain-warp strength, texels.
        softness: how gradually thickness rises from the cloud's edge (higher: softer).
    """

    kind: str
    height: float
    coverage: float
    tau_max: float
    persistence: float
    stretch: float
    angle_deg: float
    warp: float
    softness: float


def sample_layers(rng: np.random.Generator) -> list[Layer]:
    """One to three layers, highest first: cirrus and veils above, cumulus or stratus below."""
    layers = []
    if rng.uniform() < 0.35:
        layers.append(Layer("cirrus", rng.uniform(0.25, 0.6), rng.uniform(0.1, 0.7),
                            rng.uniform(0.5, 2.5), rng.uniform(0.55, 0.7), rng.uniform(2.0, 5.0),
                            rng.uniform(0, 180), rng.uniform(20, 60), rng.uniform(0.8, 1.6)))
    if rng.uniform() < 0.2:
        layers.append(Layer("veil", rng.uniform(0.3, 0.6), rng.uniform(0.2, 0.8),
                            rng.uniform(0.4, 1.5), rng.uniform(0.45, 0.6), rng.uniform(1.0, 3.0),
                            rng.uniform(0, 180), rng.uniform(5, 30), rng.uniform(0.8, 1.5)))
    low = rng.uniform()
    if low < 0.65:
        layers.append(Layer("cumulus", rng.uniform(0.05, 0.25), rng.uniform(0.15, 0.75),
                            rng.uniform(6.0, 60.0), rng.uniform(0.5, 0.68), rng.uniform(1.0, 1.6),
                            rng.uniform(0, 180), rng.uniform(5, 40), rng.uniform(0.15, 0.5)))
    elif low < 0.9 or not layers:
        layers.append(Layer("stratus", rng.uniform(0.05, 0.2), rng.uniform(0.3, 0.8),
                            rng.uniform(3.0, 40.0), rng.uniform(0.5, 0.65), rng.uniform(1.0, 2.5),
                            rng.uniform(0, 180), rng.uniform(5, 40), rng.uniform(0.3, 1.0)))
    return layers


def layer_thickness(
    rng: np.random.Generator, layer: Layer, rays: np.ndarray, sun_h: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The layer's vertical optical depth where each ray meets it, and its relief towards the sun.

    Args:
        rays: (H, W, 3) unit rays, east-north-up, every one above the horizon.
        sun_h: (2,) the sun's horizontal direction (east, north), unit or zero.

    Returns:
        tau_v: (H, W) float32 vertical optical depth (0 where no cloud).
        relief: (H, W) float32 in [-1, 1]: positive where the cloud thins towards the sun
            (its sunward side, lit), negative where it thickens (shadowed).
    """
    n = TEXTURE_PX
    tex = fbm_texture(rng, layer.persistence)
    warp_u = fbm_texture(rng, 0.5, base_cells=4)
    warp_v = fbm_texture(rng, 0.5, base_cells=4)
    up = np.maximum(rays[..., 2], 1e-3)
    # the plane at `height` (in field periods) is met at horizontal offset height * d_h / d_up
    x = layer.height * rays[..., 0] / up * n
    y = layer.height * rays[..., 1] / up * n
    c, s = np.cos(np.radians(layer.angle_deg)), np.sin(np.radians(layer.angle_deg))
    u = (c * x + s * y) / layer.stretch + rng.uniform(0, n)
    v = -s * x + c * y + rng.uniform(0, n)
    u = u + layer.warp * _remap(warp_u, u * 0.5, v * 0.5)
    v = v + layer.warp * _remap(warp_v, u * 0.5, v * 0.5)
    field = _remap(tex, u, v)
    # where the field's level passes the coverage quantile there is cloud; thickness rises
    # from there over `softness` deviations, which makes soft, fractal edges
    cut = float(np.quantile(tex, 1.0 - layer.coverage))
    thick = np.clip((field - cut) / layer.softness, 0.0, None)
    thick = thick / (1.0 + thick)  # saturates: cores are thick, not unbounded
    # billows: finer structure inside the cloud modulates its depth (and so its shading)
    billow = _remap(fbm_texture(rng, 0.6, base_cells=16), u * 2.0, v * 2.0)
    tau_v = (layer.tau_max * thick * np.exp(0.35 * billow)).astype(np.float32)
    step = 6.0  # texels towards the sun, in the layer's own (stretched) coordinates
    du = (c * sun_h[0] + s * sun_h[1]) / layer.stretch * step
    dv = (-s * sun_h[0] + c * sun_h[1]) * step
    ahead = np.clip((_remap(tex, u + du, v + dv) - cut) / layer.softness, 0.0, None)
    ahead = ahead / (1.0 + ahead)
    relief = np.clip((thick - ahead) * 4.0, -1.0, 1.0).astype(np.float32)
    return tau_v, relief


def perez(cos_theta: np.ndarray, gamma: np.ndarray, turbidity: float) -> np.ndarray:
    """Perez et al.'s sky luminance F(theta, gamma), Preetham et al.'s luminance coefficients."""
    t = turbidity
    a, b = 0.1787 * t - 1.4630, -0.3554 * t + 0.4275
    c, d, e = -0.0227 * t + 5.3251, 0.1206 * t - 2.5771, -0.0670 * t + 0.3703
    ct = np.maximum(cos_theta, 0.02)
    return (1.0 + a * np.exp(b / ct)) * (1.0 + c * np.exp(d * gamma) + e * np.cos(gamma) ** 2)


def sky_radiance(
    rng: np.random.Generator, rays: np.ndarray, sun: np.ndarray
) -> tuple[np.ndarray, dict]:
    """Linear RGB sky radiance (H, W, 3) for a sun direction; and what was drawn."""
    turbidity = float(rng.uniform(1.8, 6.0))
    cos_t = rays[..., 2]
    gamma = np.arccos(np.clip(rays @ sun, -1.0, 1.0))
    sun_zenith = float(np.arccos(np.clip(sun[2], -1, 1)))
    lum = perez(cos_t, gamma, turbidity) / perez(np.array(1.0), np.array(sun_zenith), turbidity)
    # zenith colour: deep blue in clear air, paler in turbid; the horizon is whiter
    depth = float(rng.uniform(0.0, 1.0)) * (6.0 - turbidity) / 4.2
    zenith = np.array([0.03 + 0.10 * (1 - depth), 0.12 + 0.14 * (1 - depth), 0.55], np.float32)
    horizon = np.array([0.45, 0.58, 0.80], np.float32) * rng.uniform(0.9, 1.1)
    w = np.clip(1.0 - cos_t, 0.0, 1.0)[..., None] ** rng.uniform(1.5, 3.5)
    colour = zenith * (1 - w) + horizon * w
    whiten = np.exp(-gamma / np.radians(rng.uniform(8.0, 25.0)))[..., None]  # the aureole
    colour = colour * (1 - 0.7 * whiten) + 0.7 * whiten * np.float32(0.8)
    sky = (colour * lum[..., None]).astype(np.float32)
    return sky, {"turbidity": turbidity, "blue_depth": depth}


def hg_phase(cos_g: np.ndarray, g: float = HG_G) -> np.ndarray:
    """Henyey-Greenstein phase function, normalised to 1 for isotropic scattering."""
    return (1 - g * g) / np.power(1 + g * g - 2 * g * cos_g, 1.5)


def cloud_radiance(
    tau: np.ndarray, relief: np.ndarray, cos_g: np.ndarray, sun_level: float, fill: np.ndarray
) -> np.ndarray:
    """What a cloud of slant optical depth tau sends along the ray, linear RGB (H, W, 3).

    Diffuse light through the layer falls as ``1 / (1 + 0.75 (1 - g) tau)``: thin cloud is
    bright, thick bases grey. Single forward scattering ``P_HG tau exp(-tau)`` peaks on thin
    edges near the sun (silver linings). The sunward relief brightens, the shadowed side dims.
    """
    opacity = 1.0 - np.exp(-tau)
    diffuse = 1.0 / (1.0 + 0.75 * (1.0 - HG_G) * tau)
    direct = 0.08 * hg_phase(cos_g) * tau * np.exp(-tau)
    lit = diffuse * (1.0 + 0.35 * relief)
    grey = (sun_level * (lit * opacity + direct))[..., None] * _SUN_RGB
    return grey + fill * (opacity * (1.0 - 0.5 * diffuse))[..., None]


def camera_response(
    rng: np.random.Generator, linear_rgb: np.ndarray
) -> tuple[np.ndarray, dict]:
    """Linear scene RGB -> 8-bit BGR as a consumer camera would write it; and the draws.

    Exposure puts a high percentile near white, white balance tilts red/blue, a defocus blur,
    then a tone curve (sRGB-like gamma or a filmic curve), saturation, unsharp masking, JPEG.
    """
    img = linear_rgb * np.float32(1.0 / max(float(np.percentile(linear_rgb, 99.5)), 1e-6))
    img *= np.float32(np.exp(rng.uniform(np.log(0.55), np.log(1.15))))
    img *= np.exp(rng.normal(0, 0.04, 3)).astype(np.float32)
    blur = float(rng.uniform(0.0, 1.6))
    if blur > 0.3:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    filmic = bool(rng.uniform() < 0.5)
    x = np.clip(img, 0.0, None)
    if filmic:  # Narkowicz's fit of the ACES curve, then display gamma
        x = np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0, 1) ** (1 / 2.2)
    else:
        x = np.clip(x, 0, 1) ** np.float32(1.0 / rng.uniform(1.8, 2.4))
    sat = float(rng.uniform(0.75, 1.5))
    grey = x.mean(axis=-1, keepdims=True)
    x = np.clip(grey + (x - grey) * sat, 0, 1)
    sharpen = float(rng.uniform(0.0, 1.2))
    if sharpen > 0.1:
        soft = cv2.GaussianBlur(x, (0, 0), 1.5)
        x = np.clip(x + sharpen * (x - soft), 0, 1)
    bgr = np.clip(x[..., ::-1] * 255.0 + 0.5, 0, 255).astype(np.uint8)
    quality = int(rng.integers(55, 96)) if rng.uniform() < 0.7 else 0
    if quality:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
        bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR) if ok else bgr
    return np.ascontiguousarray(bgr), {
        "blur": blur, "filmic": filmic, "saturation": sat, "sharpen": sharpen, "jpeg": quality,
    }


def render_sky_photo(
    rng: np.random.Generator, camera: Camera, channels: int = 3
) -> tuple[RenderResult, dict]:
    """One sky photograph with its exact cloud mask (see the module docstring).

    Returns:
        the render (image (H, W, 3) BGR or (H, W) uint8; mask = tau >= MASK_TAU; instances =
        the mask's 8-connected regions, 1..K; alpha = 1 - exp(-tau)) and what was drawn.
    """
    view = sample_view(rng, camera)
    rays = view_rays(camera, view)
    sun_el = np.radians(rng.uniform(8.0, 80.0))
    sun_az = np.radians(rng.uniform(0.0, 360.0))
    sun = np.array([np.cos(sun_el) * np.sin(sun_az), np.cos(sun_el) * np.cos(sun_az),
                    np.sin(sun_el)], np.float32)
    sun_h = sun[:2] / max(float(np.linalg.norm(sun[:2])), 1e-6)
    sky, sky_info = sky_radiance(rng, rays, sun)
    cos_g = np.clip(rays @ sun, -1.0, 1.0)
    sun_level = float(rng.uniform(0.7, 1.3)) * float(np.percentile(sky, 90)) * 2.2
    fill = (sky.mean(axis=(0, 1)) * np.float32(rng.uniform(0.6, 1.4))).astype(np.float32)
    slant = 1.0 / np.maximum(rays[..., 2], np.sin(np.radians(MIN_ELEVATION_DEG)))
    radiance = sky
    tau_total = np.zeros(rays.shape[:2], np.float32)
    layers = sample_layers(rng)
    for layer in layers:  # highest first: each nearer layer is composited over the ones behind
        tau_v, relief = layer_thickness(rng, layer, rays, sun_h)
        tau = tau_v * slant
        light = cloud_radiance(tau, relief, cos_g, sun_level, fill)
        radiance = radiance * np.exp(-tau)[..., None] + light
        tau_total += tau
    image, cam_info = camera_response(rng, radiance)
    if channels == 1:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    alpha = (1.0 - np.exp(-tau_total)).astype(np.float32)
    mask = alpha >= CLOUD_ALPHA  # tau >= MASK_TAU, stated the way of every other style
    _n, instances = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    instances = instances.astype(np.int32)
    info = {
        "elevation_deg": view.elevation_deg,
        "azimuth_deg": view.azimuth_deg,
        "roll_deg": view.roll_deg,
        "sun_elevation_deg": float(np.degrees(sun_el)),
        "sun_angle_deg": float(np.degrees(np.arccos(np.clip(
            sun @ rays[rays.shape[0] // 2, rays.shape[1] // 2], -1, 1)))),
        "layers": [layer.kind for layer in layers],
        **sky_info,
        **cam_info,
    }
    return RenderResult(image, mask, instances, alpha), info
