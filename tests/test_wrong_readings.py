"""Issue 25, part 4: files read by what their bytes are, not their names, and problems on stderr.

- a mask is lossy (JPEG, lossy WebP) by its content: JPEG bytes under a ``.png`` name are
  thresholded at half range like a ``.jpg`` (nonzero-is-cloud made compression noise cloud);
- ``export --weights`` on a file that is neither a zip nor a pickle says so, with its bytes;
- ``data check`` problems go to stderr (the import-bag case is in tests/bags/test_bags_import.py).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from skysense.cli import main
from skysense.core.errors import DataError
from skysense.formats.checkpoint import sniff
from skysense.formats.images import lossy_format, read_mask, read_mask_values

# A 20 x 28 px cloud off the 8 x 8 JPEG grid: every block it touches gets ringing.
TRUTH = np.zeros((48, 64), np.uint8)
TRUTH[10:30, 13:41] = 255
AREA = 20 * 28


def _encoded(img: np.ndarray, ext: str, *params: int) -> bytes:
    ok, buf = cv2.imencode(ext, img, list(params))
    assert ok
    return buf.tobytes()


def test_jpeg_bytes_under_a_png_name_read_as_the_jpeg_they_are(tmp_path: Path) -> None:
    """At quality 75 the ringing makes 758 pixels nonzero (1.35x the 560 of the cloud);
    the half-range threshold gives back the 560 exactly, whatever the file is called."""
    jpeg = _encoded(TRUTH, ".jpg", cv2.IMWRITE_JPEG_QUALITY, 75)
    assert np.count_nonzero(cv2.imdecode(np.frombuffer(jpeg, np.uint8), 0)) > 1.3 * AREA
    (tmp_path / "m.png").write_bytes(jpeg)
    (tmp_path / "m.jpg").write_bytes(jpeg)
    as_png, as_jpg = read_mask(tmp_path / "m.png"), read_mask(tmp_path / "m.jpg")
    assert as_png.sum() == AREA and np.array_equal(as_png, TRUTH > 0)
    assert np.array_equal(as_png, as_jpg)


def test_a_named_value_on_jpeg_bytes_is_refused_whatever_the_name(tmp_path: Path) -> None:
    path = tmp_path / "B1_GT.png"
    path.write_bytes(_encoded(TRUTH, ".jpg"))
    with pytest.raises(DataError, match="ignore_value needs a lossless mask: JPEG") as exc:
        read_mask_values(path, ignore_value=128)
    assert str(exc.value).startswith(f"{path}: ") and "\n" not in str(exc.value)


def test_a_0_1_mask_saved_as_jpeg_is_refused_not_read_as_cloudless(tmp_path: Path) -> None:
    """Values 0 and 1 stay below 128 after JPEG: the threshold would find no cloud at all."""
    path = tmp_path / "m.png"
    path.write_bytes(_encoded((TRUTH > 0).astype(np.uint8), ".jpg"))
    with pytest.raises(DataError, match=r"JPEG mask with no value at half range \(largest 1\)"):
        read_mask(path)
    blank = tmp_path / "blank.jpg"  # a cloudless JPEG decodes to exact zeros: still read
    blank.write_bytes(_encoded(np.zeros((48, 64), np.uint8), ".jpg"))
    assert not read_mask(blank).any()


def test_lossy_webp_is_thresholded_and_lossless_webp_is_exact(tmp_path: Path) -> None:
    lossy = _encoded(TRUTH, ".webp", cv2.IMWRITE_WEBP_QUALITY, 75)
    exact = _encoded((TRUTH > 0).astype(np.uint8), ".webp", cv2.IMWRITE_WEBP_QUALITY, 101)
    assert (lossy_format(lossy), lossy_format(exact)) == ("lossy WebP", None)
    (tmp_path / "lossy.png").write_bytes(lossy)
    (tmp_path / "exact.png").write_bytes(exact)
    assert np.count_nonzero(cv2.imdecode(np.frombuffer(lossy, np.uint8), 0)) > 1.5 * AREA
    assert np.array_equal(read_mask(tmp_path / "lossy.png"), TRUTH > 0)
    assert np.array_equal(read_mask(tmp_path / "exact.png"), TRUTH > 0)  # 0/1: nonzero rule


@pytest.mark.parametrize(
    ("head", "kind"),
    [
        (b"\xff\xd8\xff\xe0\x00\x10JFIF", "JPEG"),
        (b"\x89PNG\r\n\x1a\n", None),
        (b"RIFF\x1a\x00\x00\x00WEBPVP8X\x0a\x00\x00\x00" + bytes(10) + b"VP8 \x00\x00\x00\x00",
         "lossy WebP"),
        (b"RIFF\x1a\x00\x00\x00WEBPVP8X\x0a\x00\x00\x00" + bytes(10) + b"VP8L\x00\x00\x00\x00",
         None),
        (b"RIFF\x04\x00\x00\x00WAVE", None),
    ],
    ids=["jpeg", "png", "extended-lossy-webp", "extended-lossless-webp", "riff-not-webp"],
)
def test_lossy_format_reads_the_magic_bytes(head: bytes, kind: str | None) -> None:
    assert lossy_format(head) == kind


def test_the_bag_importer_thresholds_a_jpeg_mask_sent_as_png() -> None:
    """A CompressedImage that says 'png' but holds JPEG bytes: the same rule as a mask file."""
    from skysense.bags import messages as m
    from skysense.bags.collect import _mask_png

    msg = m.compressed_msg(0, "cam", _encoded(TRUTH, ".jpg", cv2.IMWRITE_JPEG_QUALITY, 75), ".png")
    png = _mask_png(msg, m.COMPRESSED)
    assert np.array_equal(cv2.imdecode(np.frombuffer(png, np.uint8), 0), TRUTH)


# ----------------------------------------------------------------------------------------------
# checkpoints


def test_sniff_names_what_is_not_a_zip_or_a_pickle(tmp_path: Path) -> None:
    junk = tmp_path / "junk.pt"
    junk.write_bytes(bytes([0x3F, 0xA1, 0x07, 0x00, 0xFF, 0x10, 0x20, 0x30, 0x40]))
    assert sniff(junk) == ("not a skysense checkpoint (neither a zip nor a pickle: "
                           "starts with 3f a1 07 00 ff 10 20 30 ...)")
    lfs = tmp_path / "lfs.pt"  # a Git LFS pointer checked out in place of the weights
    lfs.write_bytes(b"version https://git-lfs.github.com/spec/v1\noid sha256:00\n")
    assert sniff(lfs).endswith("starts with 76 65 72 73 69 6f 6e 20 ..., text "
                               "'version https://git-lfs.github.com/spec/')")
    (tmp_path / "empty.pt").write_bytes(b"")
    assert "empty file" in sniff(tmp_path / "empty.pt")
    for ok in (b"PK\x03\x04rest", b"\x80\x02rest"):  # torch's zip and legacy pickle layouts
        (tmp_path / "ok.pt").write_bytes(ok)
        assert sniff(tmp_path / "ok.pt") is None


def test_export_of_random_bytes_says_it_is_not_a_checkpoint(tmp_path: Path, capsys) -> None:
    pytest.importorskip("torch")
    weights = tmp_path / "random.pt"
    weights.write_bytes(bytes([0x3F, 0xA1]) + np.random.default_rng(0).bytes(510))
    assert main(["export", "--weights", str(weights), "--out", str(tmp_path / "m.onnx")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"error: {weights}: not a skysense checkpoint (neither a zip nor a "
                          "pickle: starts with 3f a1 "), err
    assert len(err.splitlines()) == 1 and "code objects" not in err
    assert not (tmp_path / "m.onnx").exists()


# ----------------------------------------------------------------------------------------------
# problems on stderr


def test_data_check_problems_go_to_stderr_and_the_summary_to_stdout(tmp_path: Path,
                                                                     capsys) -> None:
    from skysense.datasets import make_toy_dataset

    root = make_toy_dataset(tmp_path / "toy", 2, 1, size=(64, 48))
    capsys.readouterr()
    assert main(["data", "check", str(root)]) == 0
    cap = capsys.readouterr()
    assert cap.out.startswith(f"{root}: OK\n") and cap.err == ""
    mask = sorted((root / "train" / "masks").iterdir())[0]
    mask.write_bytes(b"not a png")
    assert main(["data", "check", str(root)]) == 1
    cap = capsys.readouterr()
    assert cap.out == ""
    assert cap.err.splitlines() == [f"{mask}: cannot decode image (corrupt, or not an image file)",
                                    f"1 problem(s) in {root}"]
