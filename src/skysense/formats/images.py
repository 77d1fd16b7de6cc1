"""The one reader of image and mask files, with one set of rules for datasets, clips and models.

What is accepted, and how (what ``data check``, ``run``, ``segment``, ``eval`` and the exporter
all rely on):

- images: 8-bit PNG/JPEG/BMP/TIFF, grayscale or BGR; an alpha channel is dropped (clouds are
  opaque; the formats have no transparency); a 1-channel image stored as 3 equal channels
  stays 3-channel. 16-bit and float images are refused with a message saying to convert them
  to 8 bits (a silent ``>> 8`` or rescale would crush a 14-bit infrared range).
- masks: nonzero = cloud (DESIGN.md), so 0/255 and 0/1 masks read the same; a 16-bit mask
  works the same way; a colour mask is cloud where any colour channel is nonzero (an alpha
  channel is ignored: an opaque alpha would make every pixel cloud).
- lossy masks: whether a mask is lossy is decided by its bytes, not its name (a JPEG saved
  as ``.png`` is still a JPEG; :func:`lossy_format`). A lossy (JPEG or lossy WebP) mask is
  read as a 0/255 mask thresholded at half range, because compression leaves small nonzero
  noise around every edge (nonzero-is-cloud made 1.3x the cloud pixels of HYTA-like maps;
  HYTA publishes its ground truths as JPEG, so refusing them would refuse a real set). One
  that is not empty but has no pixel at half range (a 0/1 or class-index mask saved as JPEG)
  is refused: the threshold would silently read it as cloudless.
- named mask values (:func:`read_mask_values`): a dataset may say which value is cloud
  (``cloud_value``) and which counts in no metric (``ignore_value``, e.g. the area outside a
  fisheye lens circle). Those are exact values, so they need a lossless mask: a lossy mask
  with either is refused rather than guessed at.
- size: an image or mask over ``SKYSENSE_MAX_PIXELS`` (100 MP by default; ``core.limits``)
  is refused from its header, before anything is decoded (a 2.6 MB PNG of one colour can
  hold 30000x30000 pixels, 2.7 GB decoded).
- a missing file, a broken symlink, a zero-byte file, a file OpenCV cannot decode, a PNG
  without its ``IEND`` chunk or a JPEG without its end-of-image marker (truncated downloads:
  OpenCV would decode those to a grey bottom half with only a warning) is a DataError naming
  the file.

:func:`probe_image` reads a PNG's or JPEG's header and tail only (size, channels, bit depth,
completeness) so that opening a clip can check every frame without decoding one;
:func:`image_size_from_header` reads the size of any format Pillow identifies, from bytes too.
"""

from __future__ import annotations

import io
import os
import struct
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from skysense.core.errors import DataError
from skysense.core.limits import check_pixels

#: file suffixes read as images (lower case).
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_EIGHT_BITS = ("skysense reads 8-bit images; convert it to 8 bits first "
               "(e.g. scale its range to 0..255)")


def is_image_file(path: Path) -> bool:
    """Whether ``path`` has one of the image suffixes (case-insensitive)."""
    return path.suffix.lower() in IMAGE_SUFFIXES


def _missing(path: Path) -> DataError:
    if path.is_symlink():
        return DataError(f"broken symlink: its target {os.readlink(path)} does not exist", path)
    return DataError("file not found", path)


def _read_bytes(path: Path) -> bytes:
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise _missing(path) from None
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc
    if not data:
        raise DataError("empty file (0 bytes)", path)
    return data


def _check_complete(head: bytes, tail: bytes, path: Path) -> None:
    """Refuse truncated PNG and JPEG files, which OpenCV would half-decode silently."""
    if head.startswith(_PNG_SIGNATURE):
        if b"IEND" not in tail[-64:]:
            raise DataError("truncated PNG (no IEND chunk at the end)", path)
    elif head.startswith(b"\xff\xd8"):
        if b"\xff\xd9" not in tail[-1024:]:
            raise DataError("truncated JPEG (no end-of-image marker)", path)


def lossy_format(head: bytes) -> str | None:
    """The lossy format a file's first bytes announce ("JPEG", "lossy WebP"), or None.

    Sniffed by content, as frames are (a suffix says nothing about the bytes). WebP is a RIFF
    container whose image chunk is ``VP8 `` (lossy) or ``VP8L`` (lossless); an extended file
    (``VP8X``) is walked to its image chunk. Hand-written: neither OpenCV nor the stdlib
    reports which codec a file holds. Other lossy codecs OpenCV may decode (JPEG 2000) are not
    recognised and read as lossless.

    Args:
        head: the file's first bytes (64 are enough for JPEG and simple WebP files; pass the
            whole file for an extended WebP).
    """
    if head.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if head[:4] == b"RIFF" and head[8:12] == b"WEBP":
        at = 12
        while at + 8 <= len(head):
            kind, size = head[at:at + 4], struct.unpack("<I", head[at + 4:at + 8])[0]
            if kind == b"VP8 ":
                return "lossy WebP"
            if kind == b"VP8L":
                return None
            at += 8 + size + (size & 1)  # RIFF chunks are padded to an even size
    return None


def _decode(path: Path) -> np.ndarray:
    return _decode_data(_read_bytes(path), path)


def _decode_data(data: bytes, path: Path) -> np.ndarray:
    _check_complete(data[:16], data[-1024:], path)
    size = image_size_from_header(data)
    if size is None:  # no header we can size (not a format Pillow knows): refused, not decoded
        raise DataError("cannot decode image (corrupt, or not an image file)", path)
    check_pixels(*size, path)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise DataError("cannot decode image (corrupt, or not an image file)", path)
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] not in (3, 4)):
        raise DataError(f"unsupported image shape {img.shape}", path)
    return img


def read_image(path: str | os.PathLike, channels: int | None = None) -> np.ndarray:
    """Read an 8-bit image as (H, W) grayscale or (H, W, 3) BGR uint8.

    Args:
        path: the image file.
        channels: 1 or 3 to convert to that many channels (grey is replicated, colour is
            converted with OpenCV's BGR→grey weights); None keeps what the file holds.

    Raises:
        DataError: missing, empty, truncated, undecodable, 16-bit or float image, or one
            over ``SKYSENSE_MAX_PIXELS`` (from its header, before decoding).
    """
    path = Path(path)
    img = _decode(path)
    if img.dtype != np.uint8:
        depth = "16-bit" if img.dtype == np.uint16 else str(img.dtype)
        raise DataError(f"{depth} image: {_EIGHT_BITS}", path)
    if img.ndim == 3 and img.shape[2] == 4:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if channels == 1 and img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    elif channels == 3 and img.ndim == 2:
        img = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    elif channels not in (None, 1, 3):
        raise ValueError(f"channels must be 1, 3 or None, got {channels}")
    return np.ascontiguousarray(img)


def read_mask(path: str | os.PathLike) -> np.ndarray:
    """Read a cloud mask as (H, W) bool (see the module docstring for what counts as cloud).

    Raises:
        DataError: missing, empty, truncated, undecodable or floating-point mask file.
    """
    return read_mask_values(path)[0]


def read_mask_values(
    path: str | os.PathLike, cloud_value: int | None = None, ignore_value: int | None = None
) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a mask as cloud and ignore maps, with the dataset's named values.

    Args:
        path: the mask file.
        cloud_value: the value that is cloud; None: nonzero is cloud (DESIGN.md).
        ignore_value: the value that counts in no metric; None: nothing is ignored.

    Returns:
        ``(cloud, ignore)``: (H, W) bool each; ``ignore`` is None without ``ignore_value``.
        No pixel is both: an ignored pixel is not cloud, even where it is nonzero.

    Raises:
        DataError: what :func:`read_mask` refuses; a named value on a lossy (JPEG, WebP)
            mask; a lossy mask with no pixel at half range; a value the mask's bit depth
            cannot hold (300 in an 8-bit mask).
    """
    path = Path(path)
    data = _read_bytes(path)
    m = _decode_data(data, path)
    if m.dtype not in (np.uint8, np.uint16):
        raise DataError(f"{m.dtype} mask: expected an 8- or 16-bit integer image", path)
    if m.ndim == 3:
        m = m[:, :, :3].max(axis=2)
    named = {k: v for k, v in (("cloud_value", cloud_value), ("ignore_value", ignore_value))
             if v is not None}
    codec = lossy_format(data)
    lossy = codec is not None
    if named and lossy:
        raise DataError(f"{', '.join(named)} needs a lossless mask: {codec} compression blurs "
                        "exact values; store the masks as PNG", path)
    top = int(np.iinfo(m.dtype).max)
    for key, v in named.items():
        if v > top:
            raise DataError(f"{key} is {v} but this mask is {8 * m.itemsize}-bit "
                            f"(values 0..{top})", path)
    peak = int(m.max())
    if lossy and 0 < peak < _half_range(m.dtype):
        raise DataError(f"{codec} mask with no value at half range (largest {peak}): a lossy "
                        "mask is read as 0/255 and thresholded, which would find no cloud; "
                        "store the masks as PNG", path)
    return mask_classes(m, cloud_value, ignore_value, lossy)


def _half_range(dtype: np.dtype) -> int:
    """The cloud threshold of a lossy mask: 128 for 8 bits, 32768 for 16."""
    return (int(np.iinfo(dtype).max) + 1) // 2


def mask_classes(
    raw: np.ndarray, cloud_value: int | None, ignore_value: int | None, lossy: bool = False
) -> tuple[np.ndarray, np.ndarray | None]:
    """Cloud and ignore maps of a decoded (H, W) integer mask (the rule of read_mask_values).

    ``lossy`` (a JPEG or lossy WebP mask without named values) thresholds cloud at half range.
    """
    ignore = None if ignore_value is None else raw == ignore_value
    if cloud_value is not None:
        cloud = raw == cloud_value
    elif lossy:
        cloud = raw >= _half_range(raw.dtype)
    else:
        cloud = raw != 0
    if ignore is not None:
        cloud &= ~ignore
    return cloud, ignore


# ----------------------------------------------------------------------------------------------
# headers only


@dataclass(frozen=True)
class ImageHeader:
    """What a PNG's or JPEG's header says: size (px), channels and bits per sample."""

    width: int
    height: int
    channels: int
    bits: int


_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 1, 6: 3}  # colour type -> channels after dropping alpha


def _png_header(head: bytes, path: Path) -> ImageHeader:
    if len(head) < 26 or head[12:16] != b"IHDR":
        raise DataError("corrupt PNG (no IHDR header)", path)
    width, height, bits, colour = struct.unpack(">IIBB", head[16:26])
    if colour not in _PNG_CHANNELS:
        raise DataError(f"corrupt PNG (colour type {colour})", path)
    return ImageHeader(width, height, _PNG_CHANNELS[colour], 8 if colour == 3 else bits)


def _jpeg_header(fh, path: Path) -> ImageHeader:
    """Walk the JPEG segments to the first start-of-frame marker."""
    fh.seek(2)
    while True:
        marker = fh.read(2)
        if len(marker) < 2 or marker[0] != 0xFF:
            raise DataError("corrupt JPEG (no frame header)", path)
        kind = marker[1]
        if kind in (0xD8, 0x01) or 0xD0 <= kind <= 0xD7:
            continue
        size = fh.read(2)
        if len(size) < 2:
            raise DataError("corrupt JPEG (no frame header)", path)
        length = struct.unpack(">H", size)[0]
        if 0xC0 <= kind <= 0xCF and kind not in (0xC4, 0xC8, 0xCC):
            body = fh.read(6)
            if len(body) < 6:
                raise DataError("corrupt JPEG (short frame header)", path)
            bits, height, width, comps = struct.unpack(">BHHB", body)
            return ImageHeader(width, height, 1 if comps == 1 else 3, bits)
        fh.seek(length - 2, os.SEEK_CUR)


def probe_image(path: str | os.PathLike) -> ImageHeader:
    """A PNG's or JPEG's size, channels and bit depth from its header, and a completeness check.

    Reads a few bytes at each end of the file; nothing is decoded.

    Raises:
        DataError: missing, empty, truncated, or not a PNG or JPEG.
    """
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            head = fh.read(32)
            if not head:
                raise DataError("empty file (0 bytes)", path)
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 1024))
            _check_complete(head, fh.read(), path)
            if head.startswith(_PNG_SIGNATURE):
                return _png_header(head, path)
            if head.startswith(b"\xff\xd8"):
                return _jpeg_header(fh, path)
    except FileNotFoundError:
        raise _missing(path) from None
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc
    raise DataError("not a PNG or JPEG image", path)


def check_image_header(header: ImageHeader, path: Path) -> None:
    """Apply :func:`read_image`'s rule to a header: 8 bits per sample.

    Raises:
        DataError: a 16-bit (or other non-8-bit) image, with the same advice as read_image.
    """
    if header.bits != 8:
        raise DataError(f"{header.bits}-bit image: {_EIGHT_BITS}", path)


def _pillow_size(fh) -> tuple[int, int] | None:
    """(W, H) from Pillow's header parsers, or None when no format accepts the bytes.

    Pillow's ``Image.open`` would refuse images over its own decompression-bomb limit without
    saying their size, so its registered openers (``Image.OPEN``, filled by
    ``Image.register_open``) are called directly: each reads the header only.
    """
    from PIL import Image

    Image.init()
    fh.seek(0)
    prefix = fh.read(16)
    for factory, accept in list(Image.OPEN.values()):
        try:
            if accept is not None and accept(prefix) is not True:
                continue
            fh.seek(0)
            with factory(fh, "") as im:
                return int(im.size[0]), int(im.size[1])
        except Exception:  # a parser that fails on these bytes: try the next one
            continue
    return None


def image_size_from_header(data_or_path: bytes | str | os.PathLike) -> tuple[int, int] | None:
    """An image's (width, height) in pixels from its header; nothing is decoded.

    PNG and JPEG are read by this module's own header parsers (as :func:`probe_image`);
    BMP, TIFF, WebP and the other formats Pillow knows by Pillow's lazy open.

    Args:
        data_or_path: the file's bytes (e.g. a bag's CompressedImage), or its path.

    Returns:
        ``(width, height)``, or None when no known format matches (not an image, or a
        corrupt header).

    Raises:
        DataError: a path that cannot be read.
    """
    if isinstance(data_or_path, (bytes, bytearray, memoryview)):
        return _size_of(io.BytesIO(bytes(data_or_path)))
    path = Path(data_or_path)
    try:
        with open(path, "rb") as fh:
            return _size_of(fh)
    except FileNotFoundError:
        raise _missing(path) from None
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror or exc}", path) from exc


def _size_of(fh) -> tuple[int, int] | None:
    head = fh.read(32)
    try:
        if head.startswith(_PNG_SIGNATURE):
            h = _png_header(head, Path("png"))
            return h.width, h.height
        if head.startswith(b"\xff\xd8"):
            h = _jpeg_header(fh, Path("jpeg"))
            return h.width, h.height
    except (DataError, struct.error):
        pass  # what the short parsers do not follow (e.g. JPEG fill bytes), Pillow may
    return _pillow_size(fh)
