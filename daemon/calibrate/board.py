"""The ChArUco calibration board: its description, drawing, printing and detection.

A board is described by `BoardSpec` (squares across and down, square and
marker sides in metres, ArUco dictionary). The same spec must be given to
every calibration step, so `BoardSpec.text` gives a compact form
(``7x5:40:30:DICT_5X5_100``, lengths in millimetres) that the `board`
command prints and `--board` accepts.

Board frame (OpenCV's): origin at the outer top-left corner of the printed
pattern, x to the right along the first row, y down the page, z into the page.

Printing: the PNG carries its resolution in a ``pHYs`` chunk and the PDF places
the OpenCV-rendered image at exactly the stated physical size on an A4 page
(or a page fitted to the board when it does not fit A4, or, with tiling, on
A4 sheets of whole squares to tape together), so "print at 100 %" gives
squares of the stated side. Users should still measure one square.
"""

from __future__ import annotations

import logging
import re
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

logger = logging.getLogger(__name__)

MM_PER_INCH = 25.4
PT_PER_MM = 72.0 / MM_PER_INCH
A4_MM = (210.0, 297.0)
PAGE_MARGIN_MM = 5.0
REFINE_BELOW_PX = 25.0  # squares smaller than this (px) get the adaptive window


class BoardError(ValueError):
    """A board description is malformed; the message says which part and how to write it."""


@dataclass(frozen=True)
class BoardSpec:
    """A ChArUco board.

    Attributes
    ----------
    squares : tuple[int, int]
        Squares across (x) and down (y).
    square_m, marker_m : float
        Side of a chessboard square and of an ArUco marker, metres.
    dictionary : str
        Name of an OpenCV predefined dictionary (``DICT_5X5_100``).
    legacy : bool
        OpenCV < 4.6 / calib.io layout (matters only for an even number of rows).
    """

    squares: tuple[int, int] = (7, 5)
    square_m: float = 0.040
    marker_m: float = 0.030
    dictionary: str = "DICT_5X5_100"
    legacy: bool = False

    def __post_init__(self) -> None:
        nx, ny = self.squares
        if nx < 3 or ny < 3:
            raise BoardError(f"board: need at least 3x3 squares, got {nx}x{ny}")
        if not self.square_m > 0 or not self.marker_m > 0:
            raise BoardError("board: square and marker sides must be positive")
        if self.marker_m >= self.square_m:
            raise BoardError(
                f"board: the marker ({self.marker_m * 1000:g} mm) must be smaller than the "
                f"square ({self.square_m * 1000:g} mm); 75 % of the square is usual"
            )
        if not hasattr(cv2.aruco, self.dictionary) or not self.dictionary.startswith("DICT_"):
            raise BoardError(
                f"board: unknown ArUco dictionary {self.dictionary!r}; use e.g. DICT_5X5_100"
            )
        needed = (nx * ny) // 2
        available = cv2.aruco.getPredefinedDictionary(
            getattr(cv2.aruco, self.dictionary)
        ).bytesList.shape[0]
        if needed > available:
            raise BoardError(
                f"board: {nx}x{ny} squares need {needed} markers but {self.dictionary} has "
                f"{available}; use a larger dictionary such as DICT_5X5_250"
            )

    @property
    def size_m(self) -> tuple[float, float]:
        """Width and height of the printed pattern in metres."""
        return self.squares[0] * self.square_m, self.squares[1] * self.square_m

    @property
    def n_corners(self) -> int:
        """Number of inner chessboard corners (the points ChArUco detection returns)."""
        return (self.squares[0] - 1) * (self.squares[1] - 1)

    @property
    def text(self) -> str:
        """The compact form accepted by `parse_board` / ``--board``."""
        s = (
            f"{self.squares[0]}x{self.squares[1]}:{self.square_m * 1000:g}:"
            f"{self.marker_m * 1000:g}:{self.dictionary}"
        )
        return s + (":legacy" if self.legacy else "")

    def make(self) -> cv2.aruco.CharucoBoard:
        """The OpenCV board object."""
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        board = cv2.aruco.CharucoBoard(self.squares, self.square_m, self.marker_m, dictionary)
        board.setLegacyPattern(self.legacy)
        return board


def parse_squares(text: str) -> tuple[int, int]:
    """``"7x5"`` -> ``(7, 5)`` (squares across, squares down)."""
    m = re.fullmatch(r"\s*(\d+)\s*[xX×]\s*(\d+)\s*", text)
    if not m:
        raise BoardError(f"board squares: expected ACROSSxDOWN such as 7x5, got {text!r}")
    return int(m.group(1)), int(m.group(2))


def parse_board(text: str) -> BoardSpec:
    """A board from its compact form ``7x5:40:30[:DICT_5X5_100][:legacy]`` (millimetres)."""
    parts = [p.strip() for p in text.split(":")]
    if len(parts) < 3:
        raise BoardError(
            f"--board: expected ACROSSxDOWN:SQUARE_MM:MARKER_MM[:DICT], such as "
            f"7x5:40:30:DICT_5X5_100, got {text!r}"
        )
    squares = parse_squares(parts[0])
    try:
        square_mm, marker_mm = float(parts[1]), float(parts[2])
    except ValueError:
        raise BoardError(
            f"--board: square and marker sides must be millimetres, got {text!r}"
        ) from None
    dictionary = "DICT_5X5_100"
    legacy = False
    for extra in parts[3:]:
        if extra.lower() == "legacy":
            legacy = True
        else:
            dictionary = extra.upper()
    return BoardSpec(squares, square_mm / 1000.0, marker_mm / 1000.0, dictionary, legacy)


def render_board(spec: BoardSpec, px_per_square: int) -> NDArray[np.uint8]:
    """The board pattern as a grey image, exactly ``px_per_square`` pixels per square.

    Returns
    -------
    (squares_y * px_per_square, squares_x * px_per_square) uint8 ndarray
        No margin: the image edge is the pattern edge (the board frame's origin
        is the top-left image corner).
    """
    if px_per_square < 8:
        raise BoardError("board image: need at least 8 pixels per square to draw the markers")
    w = spec.squares[0] * px_per_square
    h = spec.squares[1] * px_per_square
    img = spec.make().generateImage((w, h), marginSize=0, borderBits=1)
    return np.ascontiguousarray(img, dtype=np.uint8)


def _png_with_dpi(img: NDArray[np.uint8], px_per_metre: int) -> bytes:
    """PNG bytes of ``img`` with a ``pHYs`` chunk so viewers print it at the right size."""
    ok, buf = cv2.imencode(".png", img)  # privacy-ok: the printable board, never a camera frame
    if not ok:
        raise BoardError("board: OpenCV could not encode the PNG")
    data = buf.tobytes()
    # Insert pHYs right after IHDR (8-byte signature + 25-byte IHDR chunk).
    payload = b"pHYs" + struct.pack(">IIB", px_per_metre, px_per_metre, 1)
    chunk = struct.pack(">I", 9) + payload + struct.pack(">I", zlib.crc32(payload) & 0xFFFFFFFF)
    return data[:33] + chunk + data[33:]


def page_mm(board_mm: tuple[float, float]) -> tuple[float, float]:
    """A4 (portrait or landscape) when the board fits with margins, else a fitted page."""
    bw, bh = board_mm
    for pw, ph in (A4_MM, A4_MM[::-1]):
        if bw + 2 * PAGE_MARGIN_MM <= pw and bh + 2 * PAGE_MARGIN_MM <= ph:
            return pw, ph
    return bw + 2 * PAGE_MARGIN_MM, bh + 2 * PAGE_MARGIN_MM


@dataclass(frozen=True)
class PdfPage:
    """One PDF page: a grey image placed at an exact physical size, and a caption.

    ``place_mm`` is ``(x, y, width, height)`` of the image from the page's
    bottom-left corner, millimetres (PDF's own origin).
    """

    size_mm: tuple[float, float]
    image: NDArray[np.uint8]
    place_mm: tuple[float, float, float, float]
    caption: tuple[str, ...] = ()


def _pdf_text(text: str) -> str:
    ascii_text = text.encode("ascii", "replace").decode("ascii")
    return ascii_text.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")


def _pdf(pages: list[PdfPage]) -> bytes:
    """A PDF of ``pages``: lossless (Flate) grey images at exact sizes, Helvetica captions."""
    n = len(pages)
    first = 4  # objects 1-3: catalog, page tree, font; then 3 per page
    kids = " ".join(f"{first + 3 * k} 0 R" for k in range(n))
    objects = [
        b"<< /Type /Catalog /Pages 2 0 R >>",
        f"<< /Type /Pages /Kids [{kids}] /Count {n} >>".encode(),
        b"<< /Type /Font /Subtype /Type1 /BaseFont /Helvetica >>",
    ]
    for k, page in enumerate(pages):
        pw, ph = (v * PT_PER_MM for v in page.size_mm)
        x, y, w, h = (v * PT_PER_MM for v in page.place_mm)
        rows, cols = page.image.shape
        pixels = zlib.compress(page.image.tobytes(), 9)
        content = f"q {w:.4f} 0 0 {h:.4f} {x:.4f} {y:.4f} cm /Im0 Do Q".encode()
        for line_no, line in enumerate(page.caption):
            ty = y - (4.0 + 3.5 * line_no) * PT_PER_MM
            content += f"\nBT /F1 8 Tf {x:.4f} {ty:.4f} Td ({_pdf_text(line)}) Tj ET".encode()
        obj = first + 3 * k
        objects.append(
            (
                f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {pw:.4f} {ph:.4f}] "
                f"/Resources << /XObject << /Im0 {obj + 1} 0 R >> /Font << /F1 3 0 R >> >> "
                f"/Contents {obj + 2} 0 R >>"
            ).encode()
        )
        objects.append(
            (
                f"<< /Type /XObject /Subtype /Image /Width {cols} /Height {rows} "
                f"/ColorSpace /DeviceGray /BitsPerComponent 8 /Interpolate false "
                f"/Filter /FlateDecode /Length {len(pixels)} >>\nstream\n"
            ).encode()
            + pixels
            + b"\nendstream"
        )
        objects.append(
            f"<< /Length {len(content)} >>\nstream\n".encode() + content + b"\nendstream"
        )
    out = bytearray(b"%PDF-1.4\n%\xe2\xe3\xcf\xd3\n")
    offsets = []
    for i, body in enumerate(objects, start=1):
        offsets.append(len(out))
        out += f"{i} 0 obj\n".encode() + body + b"\nendobj\n"
    xref = len(out)
    out += f"xref\n0 {len(objects) + 1}\n0000000000 65535 f \n".encode()
    out += b"".join(f"{o:010d} 00000 n \n".encode() for o in offsets)
    out += (
        f"trailer\n<< /Size {len(objects) + 1} /Root 1 0 R >>\nstartxref\n{xref}\n%%EOF\n".encode()
    )
    return bytes(out)


def single_page(spec: BoardSpec, img: NDArray[np.uint8]) -> list[PdfPage]:
    """The whole board centred on one page (A4 when it fits, else a fitted page)."""
    bw, bh = (v * 1000 for v in spec.size_m)
    pw, ph = page_mm((bw, bh))
    return [PdfPage((pw, ph), img, ((pw - bw) / 2, (ph - bh) / 2, bw, bh))]


def tile_pages(spec: BoardSpec, img: NDArray[np.uint8], px: int) -> list[PdfPage]:
    """The board cut into A4 pages of whole squares, to trim and tape together.

    Each page holds a block of whole squares at the top left of the page,
    10 mm in, and a caption naming its place; cutting along the pattern
    edge where blocks meet and butting them rebuilds the board.
    """
    sq = spec.square_m * 1000
    margin, caption = 10.0, 10.0
    best: tuple[int, tuple[float, float], int, int] | None = None
    for pw, ph in (A4_MM[::-1], A4_MM):
        tx = int((pw - 2 * margin) // sq)
        ty = int((ph - 2 * margin - caption) // sq)
        if tx < 1 or ty < 1:
            continue
        n = -(-spec.squares[0] // tx) * -(-spec.squares[1] // ty)
        if best is None or n < best[0]:
            best = (n, (pw, ph), tx, ty)
    if best is None:
        raise BoardError(f"board: a {sq:g} mm square does not fit on an A4 page")
    _, (pw, ph), tx, ty = best
    cols, rows = -(-spec.squares[0] // tx), -(-spec.squares[1] // ty)
    pages = []
    for r in range(rows):
        for c in range(cols):
            x0, y0 = c * tx, r * ty
            nx, ny = min(tx, spec.squares[0] - x0), min(ty, spec.squares[1] - y0)
            tile = np.ascontiguousarray(img[y0 * px : (y0 + ny) * px, x0 * px : (x0 + nx) * px])
            joins = [
                side
                for side, ok in (
                    ("left", c > 0),
                    ("right", c < cols - 1),
                    ("top", r > 0),
                    ("bottom", r < rows - 1),
                )
                if ok
            ]
            text = (
                f"{spec.text}: sheet {r * cols + c + 1} of {rows * cols}, row {r + 1}/{rows} "
                f"(from the top), column {c + 1}/{cols} (from the left).",
                f"Trim exactly along the pattern edge at the {', '.join(joins)}; butt the "
                f"sheets edge to edge, tape them on the back, lay the board flat.",
            )
            w, h = nx * sq, ny * sq
            pages.append(PdfPage((pw, ph), tile, (margin, ph - margin - h, w, h), text))
    return pages


def write_board(
    spec: BoardSpec, path: Path, dpi: float = 300.0, tile: bool = False
) -> tuple[int, float, int]:
    """Write the printable board to ``path`` (``.png`` or ``.pdf``).

    Parameters
    ----------
    tile : bool
        PDF only: cut a board larger than A4 into A4 sheets (`tile_pages`).

    Returns
    -------
    px_per_square : int
        Pixels per square in the written image.
    dpi : float
        The exact resolution at which it prints at the stated size.
    pages : int
        Pages written (1 for a PNG).
    """
    px = max(8, round(spec.square_m * 1000 / MM_PER_INCH * dpi))
    img = render_board(spec, px)
    exact_dpi = px / (spec.square_m * 1000 / MM_PER_INCH)
    suffix = path.suffix.lower()
    pages = 1
    if suffix == ".png":
        if tile:
            raise BoardError("board: --tile makes A4 sheets, so it needs a .pdf output")
        data = _png_with_dpi(img, round(px / spec.square_m))
    elif suffix == ".pdf":
        sheets = tile_pages(spec, img, px) if tile else single_page(spec, img)
        pages = len(sheets)
        data = _pdf(sheets)
    else:
        raise BoardError(f"board: output must end in .png or .pdf, got {path.name!r}")
    path.write_bytes(data)
    logger.info("wrote %s (%d px per square, %.1f dpi, %d pages)", path, px, exact_dpi, pages)
    return px, exact_dpi, pages


@dataclass(frozen=True)
class Detection:
    """ChArUco corners found in one image.

    Attributes
    ----------
    ids : (N,) int ndarray
        Corner identifiers (index into the board's chessboard corners).
    corners : (N, 2) float64 ndarray
        Sub-pixel image positions.
    """

    ids: NDArray[np.int32]
    corners: NDArray[np.float64]


def refine_corners(
    image: NDArray[np.uint8],
    corners: NDArray[np.float32],
    fraction: float = 0.2,
    max_half: int = 4,
) -> NDArray[np.float32]:
    """Re-run `cv2.cornerSubPix` with a window scaled to each corner's squares.

    OpenCV's ChArUco refinement uses one window for every corner; on a board
    seen small or at a grazing angle (the floor board) that window reaches
    into the neighbouring markers and pulls the corner by 0.2-0.4 px, which
    moved the floor pose by over a centimetre in tests. A half-window of
    ``fraction`` times the distance to the nearest detected corner (2 to
    ``max_half`` pixels) stays inside the white gap around the corner; this
    cut the floor-pose error about fourfold on the synthetic test scenes.

    Parameters
    ----------
    image : (H, W) uint8 ndarray
    corners : (N, 2) float32 ndarray
        Corner positions to refine.

    Returns
    -------
    (N, 2) float32 ndarray
    """
    if len(corners) < 2:
        return corners
    d = np.linalg.norm(corners[:, None] - corners[None], axis=2)
    np.fill_diagonal(d, np.inf)
    dmin = d.min(axis=1)
    half = np.clip(np.floor(fraction * dmin), 2, max_half).astype(int)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 40, 1e-3)
    out = corners.copy()
    for h in np.unique(half):
        sel = (half == h) & (dmin < REFINE_BELOW_PX)
        pts = np.ascontiguousarray(corners[sel].reshape(-1, 1, 2))
        out[sel] = cv2.cornerSubPix(image, pts, (int(h), int(h)), (-1, -1), criteria).reshape(-1, 2)
    return out


class BoardDetector:
    """Detects a `BoardSpec` board in grey or colour images (one OpenCV detector, reused)."""

    def __init__(self, spec: BoardSpec, refine: bool = True) -> None:
        self.spec = spec
        self.refine = refine
        self.board = spec.make()
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE  # ChArUco refines corners
        charuco = cv2.aruco.CharucoParameters()
        charuco.minMarkers = 1
        self.detector = cv2.aruco.CharucoDetector(self.board, charuco, params)

    def detect(self, image: NDArray[np.uint8]) -> Detection | None:
        """The corners seen in ``image``; None when fewer than 4 corners are found."""
        gray = np.asarray(
            cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image, np.uint8
        )
        corners, ids, _, _ = self.detector.detectBoard(gray)
        if ids is None or len(ids) < 4:
            return None
        refined = corners.reshape(-1, 2).astype(np.float32)
        if self.refine:
            refined = refine_corners(gray, refined)
        return Detection(ids.reshape(-1).astype(np.int32), refined.astype(np.float64))

    def object_points(self, ids: NDArray[np.int32]) -> NDArray[np.float64]:
        """Board-frame positions (N, 3) in metres of the corners ``ids``."""
        return np.asarray(self.board.getChessboardCorners(), np.float64)[ids]

    def collinear(self, ids: NDArray[np.int32]) -> bool:
        """True when the corners lie on one line (no pose can be computed from them)."""
        return bool(self.board.checkCharucoCornersCollinear(ids.reshape(-1, 1)))
