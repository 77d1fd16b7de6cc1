"""Reading dataset images and masks, with one clear error for every kind of bad file.

What is accepted, and how (the documented handling the dataset check relies on):

- images: 8-bit PNG/JPEG/BMP/TIFF, grayscale or BGR; an alpha channel is dropped (clouds are
  opaque; the layout has no transparency); a 1-channel image stored as 3 equal channels stays
  3-channel. 16-bit and float images are refused with a message saying to convert them to 8
  bits (a silent ``>> 8`` would crush a 14-bit infrared range).
- masks: nonzero = cloud (DESIGN.md), so 0/255 and 0/1 masks read the same; a 16-bit mask
  works the same way (nonzero = cloud); a colour mask is cloud where any colour channel is
  nonzero (an alpha channel is ignored: an opaque alpha would make every pixel cloud);
  a JPEG mask is thresholded at 128 because lossy compression leaves small nonzero noise.
- a zero-byte file, a file OpenCV cannot decode, a PNG without its ``IEND`` chunk or a JPEG
  without its end-of-image marker (truncated downloads: OpenCV would decode those to a grey
  bottom half with only a warning) is a DataError naming the file.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from skysense.core.errors import DataError

#: file suffixes read as images (lower case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def is_image_file(path: Path) -> bool:
    """Whether ``path`` has one of the image suffixes (case-insensitive)."""
    return path.suffix.lower() in IMAGE_SUFFIXES


def _read_bytes(path: Path) -> bytes:
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc
    if not data:
        raise DataError("empty file (0 bytes)", path)
    return data


def _check_complete(data: bytes, path: Path) -> None:
    """Refuse truncated PNG and JPEG files, which OpenCV would half-decode silently."""
    if data.startswith(_PNG_SIGNATURE):
        if b"IEND" not in data[-64:]:
            raise DataError("truncated PNG (no IEND chunk at the end)", path)
    elif data.startswith(b"\xff\xd8"):
        if b"\xff\xd9" not in data[-1024:]:
            raise DataError("truncated JPEG (no end-of-image marker)", path)


def _decode(path: Path) -> np.ndarray:
    data = _read_bytes(path)
    _check_complete(data, path)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError("cannot decode image (corrupt, or not an image file)", path)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise DataError(f"unsupported image shape {img.shape}", path)
    return img


def read_image(path: str | Path, channels: int | None = None) -> np.ndarray:
    """Read an 8-bit image as (H, W) grayscale or (H, W, 3) BGR uint8.

    Args:
        path: the image file.
        channels: 1 or 3 to convert to that many channels (grey is replicated, colour is
            converted with OpenCV's BGR→grey weights); None keeps what the file holds.

    Raises:
        DataError: empty, truncated, undecodable, 16-bit or float image.
    """
    path = Path(path)
    img = _decode(path)
    if img.dtype != np.uint8:
        raise DataError(
            f"{img.dtype} image: skysense reads 8-bit images; convert it to 8 bits first "
            "(e.g. scale its range to 0..255)",
            path,
        )
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if channels == 1 and img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    elif channels == 3 and img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif channels not in (None, 1, 3):
        raise ValueError(f"channels must be 1, 3 or None, got {channels}")
    return np.ascontiguousarray(img)


def read_mask(path: str | Path) -> np.ndarray:
    """Read a cloud mask as (H, W) bool (see the module docstring for what counts as cloud).

    Raises:
        DataError: empty, truncated, undecodable or floating-point mask file.
    """
    path = Path(path)
    m = _decode(path)
    if m.dtype not in (np.uint8, np.uint16):
        raise DataError(f"{m.dtype} mask: expected an 8- or 16-bit integer image", path)
    if m.ndim == 3:
        m = m[:, :, :3].max(axis=2)
    if path.suffix.lower() in (".jpg", ".jpeg"):
        return m >= (128 if m.dtype == np.uint8 else 32768)
    return m != 0
