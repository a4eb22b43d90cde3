"""Bring a real sketch (any size, colour, stroke width, position) to the network's format.

Steps: grayscale (alpha composited on white; a photo-sized input area-reduced first) -> ink mask
(Otsu threshold; the majority class is paper, so white-on-black drawings work too) -> crop to
the ink's bounding box -> pad to a square with a margin -> resize to ``size`` -> thin strokes to
a one-pixel skeleton (Zhang-Suen) -> dilate to a standard width. The result follows the dataset
convention: ``(size, size)`` uint8, 255 paper, 0 ink. Synthetic training drawings should go
through :func:`normalize_strokes` with the same width so both look alike to the network.
"""
from __future__ import annotations

import io
import os
from pathlib import Path

import cv2
import numpy as np
from PIL import Image, UnidentifiedImageError

from shapefam.errors import InputError, check_array

DEFAULT_SIZE = 112
DEFAULT_STROKE_WIDTH = 2
DEFAULT_MARGIN = 0.08
# share of the way from the paper's tone to the ink's at which a pixel joined to ink is ink
FAINT_INK = 0.25
# a pen this thin leaves at most this share of its ink in a 3 x 3 erosion (a one-pixel pen)
THIN_PEN_CORE = 0.05
# an input larger than both of these (times the output side; pixels) is area-reduced by a whole
# factor before its ink is found: its strokes are read at about the working resolution (four
# times the output side) anyway, and a 3000 px photo took 0.1 s to prepare at full size
# (measured: its prepared strokes lie within a tenth of a pixel of those read at full size).
# An input no larger than UNBOUNDED_SIDE (a web canvas, a scan) prepares exactly as it always did.
INPUT_SIDE_PER_OUTPUT = 4
UNBOUNDED_SIDE = 1024
# strokes wider than this (pixels at the working resolution) are thinned at a coarser one
THICK_STROKE = 6.0


def load_grayscale(source, max_side: int | None = None) -> np.ndarray:
    """Read an image (path, bytes, PIL image or array) as (H, W) float32 in [0, 1]; alpha is
    composited on white. InputError for unreadable or non-image input.

    ``max_side``: an image whose longer side exceeds it is area-reduced by a whole factor
    (aspect kept) as soon as it is grey, to a longer side between half ``max_side`` and
    ``max_side``, so a huge photo costs little more than decoding it and one reduction (a JPEG
    file is decoded at a reduced scale to begin with).

    16-bit images are read on their own scale (65535 = white)."""
    return _load(source, max_side)[0]


def _load(source, max_side: int | None, keep_uint8: bool = False) -> tuple[np.ndarray, int]:
    """:func:`load_grayscale`, and the longer side the image had before any reduction. With
    ``keep_uint8`` an 8-bit grey image stays 0-255 uint8 (what :func:`ink_mask` rounds a float
    one to, so its ink is the same; it saves three passes over a photo)."""
    path, full_side = None, None
    if isinstance(source, (str, os.PathLike)):
        path = Path(source)
        if not path.is_file():
            raise InputError("image file not found", path=path)
    try:
        if isinstance(source, np.ndarray):
            arr = source
        else:
            if isinstance(source, (bytes, bytearray)):
                source = io.BytesIO(source)
            img = source if isinstance(source, Image.Image) else Image.open(source)
            full_side = max(img.size)
            if max_side is not None:
                draft_jpeg(img, max_side)
            img.load()
            if img.mode in ("RGBA", "LA", "PA") or (img.mode == "P" and "transparency" in img.info):
                img = img.convert("RGBA")
                white = Image.new("RGBA", img.size, (255, 255, 255, 255))
                img = Image.alpha_composite(white, img)
            arr = np.asarray(img.convert("L"))
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise InputError(f"not a readable image ({exc})", path=path) from exc
    arr = np.asarray(arr)
    if full_side is None:
        full_side = max(arr.shape[:2]) if arr.ndim >= 2 else 0
    # white of an integer image; a float one is on [0, 1] or, past 1, on [0, 255]
    white = {np.dtype(np.uint8): 255.0, np.dtype(np.uint16): 65535.0}.get(arr.dtype)
    if arr.ndim == 3 and arr.shape[2] in (3, 4):
        rgb = arr[..., :3].astype(np.float32)
        if arr.shape[2] == 4:
            a = arr[..., 3:4].astype(np.float32) / (white or 1.0)
            rgb = rgb * a + (white or 1.0) * (1 - a)
        arr = rgb @ np.array([0.299, 0.587, 0.114], np.float32)
    if max_side is not None and arr.ndim == 2 and arr.size and max(arr.shape) > max_side:
        arr = _reduced(arr, int(max_side))
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(f"expected a 2-D grayscale or RGB(A) image, got shape {arr.shape}",
                         path=path, field="image")
    if keep_uint8 and arr.dtype == np.uint8 and arr.max() > 1:
        return arr, full_side
    arr = arr.astype(np.float32)
    if white == 65535.0:
        arr = arr / white
    elif arr.max() > 1.0 + 1e-6:  # a 0/1 mask, even in uint8, is already on [0, 1]
        arr = arr / 255.0
    if not np.isfinite(arr).all():
        raise InputError("image contains NaN or inf", path=path, field="image")
    return arr, full_side


def input_bound(size: int) -> int:
    """The longest side :func:`preprocess_sketch` reads an input at for an output of ``size``:
    larger inputs are area-reduced first."""
    return max(INPUT_SIDE_PER_OUTPUT * int(size), UNBOUNDED_SIDE)


def draft_jpeg(img: Image.Image, max_side: int) -> None:
    """Ask a not yet decoded JPEG's decoder for its own reduced scale (by 2, 4 or 8) where the
    image is larger than ``max_side``, keeping its longer side above ``max_side`` (so it is
    still reduced, and treated as a photo, the same way whoever decodes it). Decoding a
    12-megapixel JPEG at half scale takes half the time. Any other image: nothing."""
    if img.format == "JPEG" and max(img.size) > max_side:
        f = (max_side + 1) / max(img.size)
        img.draft(img.mode, (int(np.ceil(img.size[0] * f)), int(np.ceil(img.size[1] * f))))


def _reduced(gray: np.ndarray, max_side: int) -> np.ndarray:
    """A 2-D image area-reduced by the least whole factor that brings its longer side to at
    most ``max_side`` (its scale kept: uint8 stays 0-255). A whole factor takes OpenCV's block
    average, 2-3x faster than an arbitrary one on a 12-megapixel photo; the edge is padded by
    repeating it up to a multiple of the factor."""
    h, w = gray.shape
    k = -(-max(h, w) // int(max_side))
    if gray.dtype not in (np.uint8, np.uint16, np.float32, np.float64):
        gray = gray.astype(np.float32)
    pad_h, pad_w = -h % k, -w % k
    if pad_h or pad_w:
        gray = cv2.copyMakeBorder(gray, 0, pad_h, 0, pad_w, cv2.BORDER_REPLICATE)
    return cv2.resize(gray, ((w + pad_w) // k, (h + pad_h) // k), interpolation=cv2.INTER_AREA)


def ink_mask(gray: np.ndarray, *, min_contrast: float = 0.1,
             faint: float = FAINT_INK) -> np.ndarray:
    """Ink pixels of a grayscale drawing (float in [0, 1], or uint8 0-255: the same ink as that
    image over 255): Otsu's threshold, ink = the minority side; for a one-pixel pen, also the
    faint pixels joined to that ink (hysteresis).

    A one-pixel line drawn with a soft pen (the TU-Berlin sketches at 224 px) steps from row to
    row through pixels only 35-40 % dark, on the paper side of Otsu's threshold, so it came out
    as dashes. Where the strokes are that thin (almost no ink pixel survives a 3 x 3 erosion:
    at most 2.3 % in a sample of TU-Berlin sketches, at least 11 % in our synthetic drawings),
    pixels at least ``faint`` of the way from the paper's tone to the ink's count as ink where
    they touch ink Otsu found (8-connected): the line stays whole, faint specks on their own
    stay paper. Wider strokes are left to Otsu alone, since there the faint halo would merge
    lines drawn close together.

    Raises InputError('no strokes found') when the image is (nearly) uniform.
    """
    gray = check_array("gray", gray, ndim=2, dtype_kind="fu")
    if gray.dtype.kind == "u" and gray.dtype != np.uint8:
        raise InputError(f"expected float in [0, 1] or uint8, got {gray.dtype}", field="gray")
    if gray.dtype == np.uint8:  # 0-255: what a float image in [0, 1] is rounded to below
        g8 = np.ascontiguousarray(gray)
        if int(g8.max()) - int(g8.min()) < min_contrast * 255:
            raise InputError("no strokes found", field="image")
    else:
        if float(gray.max() - gray.min()) < min_contrast:
            raise InputError("no strokes found", field="image")
        g8 = np.clip(gray * 255 + 0.5, 0, 255).astype(np.uint8)
    thr, _ = cv2.threshold(g8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    dark = g8 <= thr
    dark_count = cv2.countNonZero(dark.view(np.uint8))
    ink = dark if 2 * dark_count <= dark.size else ~dark
    ink_count = dark_count if ink is dark else dark.size - dark_count
    if ink_count == 0:
        raise InputError("no strokes found", field="image")
    core = cv2.countNonZero(cv2.erode(ink.view(np.uint8), np.ones((3, 3), np.uint8)))
    if core > THIN_PEN_CORE * ink_count:
        return ink
    paper, ink_tone = float(np.median(g8[~ink])), float(np.median(g8[ink]))
    level = paper + faint * (ink_tone - paper)
    weak = (g8 <= level) if ink_tone < paper else (g8 >= level)
    count, labels = cv2.connectedComponents((weak | ink).astype(np.uint8), connectivity=8)
    joined = np.zeros(count, bool)
    joined[np.unique(labels[ink])] = True
    joined[0] = False  # the background label of the weak mask
    return joined[labels]


def _zhang_suen_tables() -> tuple[np.ndarray, np.ndarray]:
    """Removal tables of the two Zhang-Suen sub-iterations, indexed by the 8-neighbour code
    (bit i set when neighbour P(i+2) is ink, P2 = north, clockwise)."""
    tables = np.zeros((2, 256), bool)
    for code in range(256):
        n = [(code >> i) & 1 for i in range(8)]
        b = sum(n)
        a = sum(n[i] == 0 and n[(i + 1) % 8] == 1 for i in range(8))
        p2, p4, p6, p8 = n[0], n[2], n[4], n[6]
        base = 2 <= b <= 6 and a == 1
        tables[0, code] = base and p2 * p4 * p6 == 0 and p4 * p6 * p8 == 0
        tables[1, code] = base and p2 * p4 * p8 == 0 and p2 * p6 * p8 == 0
    return tables[0], tables[1]


_ZS_TABLES = tuple(t.astype(np.uint8) for t in _zhang_suen_tables())
# correlation weights: the 8-neighbour code of every pixel in one filter pass (bit i = P(i+2))
_ZS_CODE_KERNEL = np.array([[128, 1, 2], [64, 0, 4], [32, 16, 8]], np.float32)


def zhang_suen_thin(mask: np.ndarray) -> np.ndarray:
    """One-pixel skeleton of a binary image (Zhang & Suen 1984); each sub-iteration computes the
    8-neighbour code of every pixel with one correlation (codes fit in a byte, so the uint8
    filter is exact) and looks it up in a removal table. Whole-image OpenCV passes measured 4-5x
    faster than indexing the ink pixels with numpy, with identical skeletons."""
    img = (np.asarray(mask) > 0).astype(np.uint8)
    while True:
        changed = False
        for table in _ZS_TABLES:
            code = cv2.filter2D(img, cv2.CV_8U, _ZS_CODE_KERNEL, borderType=cv2.BORDER_CONSTANT)
            remove = cv2.LUT(code, table) & img
            if remove.any():
                img ^= remove
                changed = True
        if not changed:
            return img.astype(bool)


def normalize_strokes(ink: np.ndarray, stroke_width: int = DEFAULT_STROKE_WIDTH) -> np.ndarray:
    """Thin a binary ink mask to its skeleton and dilate it to ``stroke_width`` pixels."""
    skel = zhang_suen_thin(ink)
    if stroke_width <= 1:
        return skel
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (stroke_width, stroke_width))
    return cv2.dilate(skel.astype(np.uint8), k).astype(bool)


def crop_to_square(ink: np.ndarray, margin: float = DEFAULT_MARGIN) -> np.ndarray:
    """Crop a mask to the ink's bounding box and pad it to a square, ``margin`` (fraction of the
    square's side) of paper on every side, the drawing centred."""
    ink = np.ascontiguousarray(ink, dtype=bool)
    x, y, w, h = cv2.boundingRect(ink.view(np.uint8))  # of the non-zero pixels; 5x np.nonzero's speed
    if w == 0:
        raise InputError("no strokes found", field="image")
    crop = ink[y:y + h, x:x + w]
    h, w = crop.shape
    side = int(np.ceil(max(h, w) / (1 - 2 * margin)))
    out = np.zeros((side, side), bool)
    y0, x0 = (side - h) // 2, (side - w) // 2
    out[y0:y0 + h, x0:x0 + w] = crop
    return out


def preprocess_sketch(source, size: int = DEFAULT_SIZE, *, stroke_width: int = DEFAULT_STROKE_WIDTH,
                      margin: float = DEFAULT_MARGIN, antialias: bool = False,
                      bound_input: bool = True) -> np.ndarray:
    """A sketch in the network's format.

    Parameters
    ----------
    source : path, bytes, PIL.Image or (H, W) / (H, W, 3|4) array
    size : int
        Output side in pixels.
    stroke_width : int
        Width of the normalized strokes (pixels at ``size``).
    margin : float
        Paper around the drawing, as a fraction of the side.
    antialias : bool
        Widen the skeleton at the working resolution (four times ``size``) and area-reduce it,
        so the strokes are grey where they cover part of a pixel: where a line lies is kept to
        a fraction of a pixel, which binary strokes round to the pixel grid (a proportion a few
        per cent off moves a container's lines by half a pixel at 128 px). False: binary
        strokes (what the networks shipped before this option read).
    bound_input : bool
        Area-reduce an input larger than ``INPUT_SIDE_PER_OUTPUT * size`` and
        ``UNBOUNDED_SIDE`` before finding its ink, and thin its strokes where they are still
        wider than ``THICK_STROKE`` working pixels at a coarser side (:func:`_thin_enough`).
        Every synthetic drawing and the TU-Berlin sketches are smaller and prepare exactly as
        without it. False: read a large input at full size, as before 2026-12-24 (3.5-4.5x
        slower for a 3000 px photo; kept to measure the bound against).

    Returns
    -------
    (size, size) uint8
        255 paper, 0 ink (grey levels between with ``antialias``).
    """
    if size < 8:
        raise InputError(f"size must be at least 8, got {size}", field="size")
    cap = input_bound(size)
    gray, input_side = _load(source, cap if bound_input else None, keep_uint8=True)
    ink = ink_mask(gray)
    # 1) skeleton at a working resolution (a few times the output) so the bounding box is
    #    that of the stroke centres: a thick and a thin drawing of one shape crop alike
    ink = _shrink(crop_to_square(ink, 0.02), 4 * size)
    if bound_input and input_side > cap:  # a photo (never a synthetic or TU-Berlin drawing)
        ink = _thin_enough(ink, size)
    skel = zhang_suen_thin(ink)
    if antialias:
        return _antialiased(skel, size, stroke_width, margin)
    # 2) crop the skeleton, pad with the margin, bring it to the output size; any covered
    #    pixel is ink (1-px lines), then thin again and widen to the standard stroke
    small = _shrink(crop_to_square(skel, margin), size, any_cover=True)
    out = normalize_strokes(small, stroke_width)
    return np.where(out, 0, 255).astype(np.uint8)


def stroke_width(ink: np.ndarray) -> float:
    """About how wide a binary drawing's strokes are, in pixels: twice the ink's area over its
    boundary pixels (a stroke w wide and L long has area w L and 2 L boundary pixels; a
    one-pixel line reads 2). Two passes over the image, a tenth of a distance transform's cost."""
    m = ink.astype(np.uint8)
    area = int(cv2.countNonZero(m))
    inner = int(cv2.countNonZero(cv2.erode(m, cv2.getStructuringElement(cv2.MORPH_CROSS, (3, 3)))))
    return 2.0 * area / max(area - inner, 1)


def _thin_enough(ink: np.ndarray, size: int) -> np.ndarray:
    """A reduced photo's working-resolution mask, area-reduced where its strokes are wider than
    ``THICK_STROKE`` pixels (a marker, a photographed pen), so that they are about that wide,
    to no less than twice ``size``. Thinning peels a pixel off each side per pass, over the whole
    image, so its cost grows with the width (15-70 ms for a 3000 px photo's strokes); a stroke
    that wide holds no finer detail, and the crop is still placed to half an output pixel."""
    width = stroke_width(ink)
    if width <= THICK_STROKE:
        return ink
    side = max(2 * size, int(ink.shape[0] * THICK_STROKE / width))
    return _shrink(ink, side) if side < ink.shape[0] else ink


def _antialiased(skel: np.ndarray, size: int, stroke_width: int, margin: float) -> np.ndarray:
    """A skeleton (at a working resolution) cropped with ``margin``, widened to
    ``stroke_width`` output pixels there and area-reduced to ``size``: grey stroke edges."""
    square = crop_to_square(skel, margin)
    work = 4 * size
    if square.shape[0] < work:  # a small drawing: enlarge its skeleton, then thin it again
        square = zhang_suen_thin(cv2.resize(square.astype(np.uint8), (work, work),
                                            interpolation=cv2.INTER_LINEAR) > 0)
    factor = square.shape[0] / size
    k = max(1, int(round(stroke_width * factor)))
    wide = cv2.dilate(square.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    cover = cv2.resize(wide.astype(np.float32), (size, size), interpolation=cv2.INTER_AREA)
    return np.round(255.0 * (1.0 - np.clip(cover, 0.0, 1.0))).astype(np.uint8)


def _shrink(mask: np.ndarray, side: int, *, any_cover: bool = False) -> np.ndarray:
    """Area-resize a square mask to at most ``side`` pixels. A pixel is ink when at least half
    of it was covered, or a fair part of a stroke thinner than the scale-down (so thin strokes
    survive); with ``any_cover`` any coverage counts."""
    if mask.shape[0] == side or (not any_cover and mask.shape[0] < side):
        return mask
    cover = cv2.resize(mask.astype(np.float32), (side, side), interpolation=cv2.INTER_AREA
                       if mask.shape[0] > side else cv2.INTER_LINEAR)
    if any_cover:
        return cover > 1e-3
    thr = max(min(0.5, 0.5 * side / mask.shape[0]), 1e-3)
    out = cover >= thr
    return out if out.any() else cover >= cover.max()


def to_ink(images: np.ndarray) -> np.ndarray:
    """Dataset images (..., S, S) uint8 (255 paper) -> float32 ink maps in [0, 1] (1 = ink)."""
    return 1.0 - np.asarray(images, dtype=np.float32) / 255.0
