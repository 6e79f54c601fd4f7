"""Board description, printing (PNG with DPI, PDF at physical size) and detection."""

from __future__ import annotations

import re
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from gaitwatch.daemon.calibrate.board import (
    BoardDetector,
    BoardError,
    BoardSpec,
    parse_board,
    render_board,
    write_board,
)


def test_compact_form_round_trips_and_rejects_bad_parts() -> None:
    spec = BoardSpec((9, 6), 0.03, 0.022, "DICT_4X4_50", legacy=True)
    assert parse_board(spec.text) == spec
    assert parse_board("7x5:40:30") == BoardSpec()
    with pytest.raises(BoardError, match="ACROSSxDOWN"):
        parse_board("7x5")
    with pytest.raises(BoardError, match="smaller than the square"):
        parse_board("7x5:40:40")
    with pytest.raises(BoardError, match="unknown ArUco dictionary"):
        parse_board("7x5:40:30:DICT_9X9_1")
    with pytest.raises(BoardError, match="need 60 markers"):
        BoardSpec((12, 10), 0.03, 0.02, "DICT_4X4_50")


def test_board_frame_origin_is_top_left_of_the_rendered_pattern() -> None:
    spec = BoardSpec()
    px = 60
    img = cv2.copyMakeBorder(render_board(spec, px), 40, 40, 40, 40, cv2.BORDER_CONSTANT, 255)
    det = BoardDetector(spec).detect(img)
    assert det is not None and len(det.ids) == spec.n_corners
    obj = BoardDetector(spec).object_points(det.ids)
    # pixel = metres * px/square_m + margin - 0.5 (OpenCV: integer = pixel centre)
    expected = obj[:, :2] * (px / spec.square_m) + 40 - 0.5
    assert np.abs(det.corners - expected).max() < 0.2


def test_blank_image_detects_nothing() -> None:
    rng = np.random.default_rng(3)
    img = rng.integers(0, 255, (480, 640), dtype=np.uint8)
    assert BoardDetector(BoardSpec()).detect(img) is None


def test_png_carries_its_dpi(tmp_path: Path) -> None:
    spec = BoardSpec()
    px, dpi, _ = write_board(spec, tmp_path / "b.png", dpi=200)
    data = (tmp_path / "b.png").read_bytes()
    i = data.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", data[i + 4 : i + 13])
    assert unit == 1 and ppm_x == ppm_y
    assert ppm_x / 1000 * spec.square_m * 1000 == pytest.approx(px, abs=0.5)
    assert zlib.crc32(data[i : i + 13]) == struct.unpack(">I", data[i + 13 : i + 17])[0]
    img = cv2.imread(str(tmp_path / "b.png"), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (5 * px, 7 * px)
    assert dpi == pytest.approx(200, rel=0.01)


def test_pdf_places_the_image_at_the_physical_size(tmp_path: Path) -> None:
    spec = BoardSpec()
    px, _, pages = write_board(spec, tmp_path / "b.pdf", dpi=100)
    assert pages == 1
    pdf = (tmp_path / "b.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-1.4") and pdf.rstrip().endswith(b"%%EOF")
    # the xref table points at each object
    xref = int(re.search(rb"startxref\n(\d+)", pdf).group(1))
    offsets = [int(o) for o in re.findall(rb"(\d{10}) 00000 n", pdf[xref:])]
    for k, off in enumerate(offsets, start=1):
        assert pdf[off:].startswith(f"{k} 0 obj".encode())
    media = [float(v) for v in re.search(rb"/MediaBox \[([^\]]+)\]", pdf).group(1).split()]
    assert media[2:] == pytest.approx([297 * 72 / 25.4, 210 * 72 / 25.4], abs=0.01)  # A4 landscape
    cm = [float(v) for v in re.search(rb"q ([\d. ]+) cm", pdf).group(1).split()]
    assert cm[0] / 72 * 25.4 == pytest.approx(280.0, abs=1e-3)  # 7 squares of 40 mm
    assert cm[3] / 72 * 25.4 == pytest.approx(200.0, abs=1e-3)
    m = re.search(rb"/Width (\d+) /Height (\d+).*?/Length (\d+) >>\nstream\n", pdf, re.S)
    w, h, n = (int(v) for v in m.groups())
    pixels = zlib.decompress(pdf[m.end() : m.end() + n])
    img = np.frombuffer(pixels, np.uint8).reshape(h, w)
    assert np.array_equal(img, render_board(spec, px))


def test_large_board_gets_a_fitted_page_and_bad_suffix_is_refused(tmp_path: Path) -> None:
    spec = parse_board("7x5:80:60")
    write_board(spec, tmp_path / "big.pdf", dpi=50)
    pdf = (tmp_path / "big.pdf").read_bytes()
    media = [float(v) for v in re.search(rb"/MediaBox \[([^\]]+)\]", pdf).group(1).split()]
    assert media[2] / 72 * 25.4 == pytest.approx(570.0, abs=0.01)
    with pytest.raises(BoardError, match=".png or .pdf"):
        write_board(spec, tmp_path / "b.jpg")


def test_tiled_pdf_rebuilds_the_board_from_a4_sheets(tmp_path: Path) -> None:
    spec = parse_board("7x5:80:60")
    px, _, pages = write_board(spec, tmp_path / "t.pdf", dpi=40, tile=True)
    assert pages == 8  # portrait sheets of 2x3 squares: 4 columns x 2 rows
    pdf = (tmp_path / "t.pdf").read_bytes()
    assert b"/Count 8" in pdf
    medias = re.findall(rb"/MediaBox \[0 0 ([\d.]+) ([\d.]+)\]", pdf)
    assert {(round(float(w) / 72 * 25.4), round(float(h) / 72 * 25.4)) for w, h in medias} == {
        (210, 297)
    }
    tiles = []
    for m in re.finditer(rb"/Width (\d+) /Height (\d+).*?/Length (\d+) >>\nstream\n", pdf, re.S):
        w, h, n = (int(v) for v in m.groups())
        tiles.append(
            np.frombuffer(zlib.decompress(pdf[m.end() : m.end() + n]), np.uint8).reshape(h, w)
        )
    sizes = [
        [float(v) / 72 * 25.4 for v in c.split()[:4:3]] for c in re.findall(rb"q ([\d. ]+) cm", pdf)
    ]
    assert sizes[0] == pytest.approx([160.0, 240.0], abs=1e-3)  # 2 x 3 squares of 80 mm
    assert sizes[3] == pytest.approx([80.0, 240.0], abs=1e-3)  # the last column has one square
    rows = [np.hstack(tiles[r * 4 : r * 4 + 4]) for r in range(2)]
    assert np.array_equal(np.vstack(rows), render_board(spec, px))
    assert b"sheet 1 of 8, row 1/2" in pdf and b"at the right, bottom" in pdf
    with pytest.raises(BoardError, match="needs a .pdf"):
        write_board(spec, tmp_path / "t.png", tile=True)
