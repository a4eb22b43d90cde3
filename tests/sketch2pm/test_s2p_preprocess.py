import cv2
import numpy as np
import pytest

from shapefam.errors import InputError
from shapefam.sketch2pm.preprocess import preprocess_sketch, zhang_suen_thin


def drawing(shape, offset, scale, width, ink=(0, 0, 0), paper=(255, 255, 255)):
    img = np.zeros(shape + (3,), np.uint8)
    img[:] = paper
    ox, oy = offset
    pts = lambda *p: tuple(int(round(v)) for v in p)  # noqa: E731
    cv2.circle(img, pts(ox + 50 * scale, oy + 50 * scale), int(35 * scale), ink, width)
    cv2.line(img, pts(ox, oy), pts(ox + 100 * scale, oy + 100 * scale), ink, width)
    return img


def iou(a, b):
    a, b = a < 128, b < 128
    return (a & b).sum() / (a | b).sum()


def test_shifted_thick_coloured_sketch_matches_clean_one(artifacts):
    clean = preprocess_sketch(drawing((120, 120), (10, 10), 1.0, 1), 64)
    messy = preprocess_sketch(drawing((600, 900), (380, 60), 3.7, 14, ink=(30, 40, 200),
                                      paper=(235, 240, 250)), 64)
    assert clean.shape == messy.shape == (64, 64) and clean.dtype == np.uint8
    # compare up to one pixel of misregistration
    k = np.ones((3, 3), np.uint8)
    near = lambda a, b: ((a < 128) & (cv2.erode(b, k) < 128)).sum() / (a < 128).sum()  # noqa: E731
    assert near(clean, messy) > 0.9 and near(messy, clean) > 0.9
    assert iou(clean, messy) > 0.4
    # centred with a margin
    ys, xs = np.nonzero(clean < 128)
    assert abs((ys.min() + ys.max()) / 2 - 31.5) <= 1.5 and abs((xs.min() + xs.max()) / 2 - 31.5) <= 1.5
    assert ys.min() >= 3 and xs.max() <= 60
    cv2.imwrite(str(artifacts / "sketch2pm_preprocess.png"), np.hstack([clean, messy]))


def test_white_on_black_gives_the_same_as_black_on_white():
    a = preprocess_sketch(drawing((150, 150), (20, 20), 1.0, 2), 48)
    b = preprocess_sketch(255 - drawing((150, 150), (20, 20), 1.0, 2), 48)
    assert np.array_equal(a, b)


def test_blank_and_unreadable_inputs(tmp_path):
    with pytest.raises(InputError, match="no strokes found"):
        preprocess_sketch(np.full((50, 60), 255, np.uint8))
    with pytest.raises(InputError, match="no strokes found"):
        preprocess_sketch(np.full((50, 60, 3), 3, np.uint8))
    bad = tmp_path / "x.png"
    bad.write_text("hello")
    with pytest.raises(InputError, match="not a readable image"):
        preprocess_sketch(bad)
    with pytest.raises(InputError, match="not found"):
        preprocess_sketch(tmp_path / "missing.png")


def test_png_with_alpha_path(tmp_path):
    from PIL import Image
    rgba = np.zeros((80, 80, 4), np.uint8)
    cv2.rectangle(rgba, (20, 20), (60, 50), (0, 0, 0, 255), 3)
    Image.fromarray(rgba).save(tmp_path / "a.png")
    out = preprocess_sketch(tmp_path / "a.png", 32)
    assert (out < 128).any() and (out < 128).mean() < 0.5


def test_thinning_gives_one_pixel_lines():
    m = np.zeros((30, 30), bool)
    m[10:15, 3:27] = True
    s = zhang_suen_thin(m)
    assert (s[:, 6:22].sum(0) == 1).all() and s[12, 6:22].all()


def naive_zhang_suen(mask):
    img = np.pad(mask.astype(int), 1)
    changed = True
    while changed:
        changed = False
        for step in (0, 1):
            remove = []
            for y in range(1, img.shape[0] - 1):
                for x in range(1, img.shape[1] - 1):
                    if not img[y, x]:
                        continue
                    p = [img[y - 1, x], img[y - 1, x + 1], img[y, x + 1], img[y + 1, x + 1],
                         img[y + 1, x], img[y + 1, x - 1], img[y, x - 1], img[y - 1, x - 1]]
                    b = sum(p)
                    a = sum(p[i] == 0 and p[(i + 1) % 8] == 1 for i in range(8))
                    if step == 0:
                        c = p[0] * p[2] * p[4] == 0 and p[2] * p[4] * p[6] == 0
                    else:
                        c = p[0] * p[2] * p[6] == 0 and p[0] * p[4] * p[6] == 0
                    if 2 <= b <= 6 and a == 1 and c:
                        remove.append((y, x))
            for y, x in remove:
                img[y, x] = 0
            changed |= bool(remove)
    return img[1:-1, 1:-1].astype(bool)


def test_fast_thinning_agrees_with_naive():
    rng = np.random.default_rng(0)
    m = cv2.dilate((rng.random((40, 40)) > 0.97).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    m[5:9, 2:38] = True
    assert np.array_equal(zhang_suen_thin(m), naive_zhang_suen(m))


def test_thinning_agrees_with_naive_where_ink_touches_the_border():
    rng = np.random.default_rng(1)
    m = cv2.dilate((rng.random((30, 36)) > 0.9).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    m[0, :] = m[:, -1] = True
    assert np.array_equal(zhang_suen_thin(m), naive_zhang_suen(m))


def framed_line(x: int, side: int = 1024) -> np.ndarray:
    """A square frame (which fixes the crop) with a vertical line at column ``x`` inside."""
    img = np.full((side, side), 255, np.uint8)
    cv2.rectangle(img, (40, 40), (side - 41, side - 41), 0, 6)
    cv2.line(img, (x, 200), (x, side - 200), 0, 6)
    return img


def test_antialiased_strokes_keep_where_a_line_lies_below_a_pixel():
    # at 64 px one output pixel is 14.9 input pixels: 5-pixel moves are a third of a pixel
    sides = [preprocess_sketch(framed_line(x), 64, antialias=True) for x in (500, 505, 510)]
    binary = [preprocess_sketch(framed_line(x), 64) for x in (500, 505, 510)]
    a = sides[0]
    assert a.shape == (64, 64) and a.dtype == np.uint8
    assert len(np.unique(a)) > 8  # grey edges, not two levels
    # the same ink as the binary strokes, give or take an edge
    ink = lambda im: (255.0 - im.astype(float)).sum() / 255.0  # noqa: E731
    assert abs(ink(a) - ink(binary[0])) < 0.15 * ink(binary[0])
    # where the inner line lies, read from its grey levels, moves with it (1/3 px per step)
    rows = slice(20, 44)

    def centre(im):
        w = 255.0 - im[rows, 10:54].astype(float)
        return (w * np.arange(10, 54)).sum() / w.sum()

    # (the skeleton is found at four times the output side, so to a quarter of a pixel)
    c = [centre(im) for im in sides]
    step = 5 * 64 * (1 - 2 * 0.08) / (1024 - 80)
    assert np.all(np.diff(c) > 0.1) and abs(c[2] - c[0] - 2 * step) < 0.15, (c, step)
    assert np.array_equal(preprocess_sketch(framed_line(500), 64, antialias=True), a)  # deterministic


def test_a_soft_pen_line_stays_whole(shared_data, artifacts):
    # TU-Berlin sketches at 224 px: a one-pixel pen whose line steps from row to row through
    # pixels 35-40 % dark, on the paper side of Otsu's threshold, which used to break every
    # such step (this mug came out in 12 pieces)
    mug = shared_data / "tu-berlin" / "mug" / "10961.png"
    if not mug.is_file():
        pytest.skip(f"{mug} not found")
    out = preprocess_sketch(mug, 128)
    count, _ = cv2.connectedComponents((out < 128).astype(np.uint8), connectivity=8)
    assert count - 1 <= 2  # the body and the handle
    cv2.imwrite(str(artifacts / "sketch2pm_preprocess_soft_pen.png"), out)


def test_faint_specks_on_their_own_stay_paper():
    img = np.full((200, 200), 255, np.uint8)
    cv2.circle(img, (100, 100), 60, 0, 2)
    specks = img.copy()
    specks[20:22, 20:22] = 200  # faint (a fifth of the way to ink), touching no ink
    assert np.array_equal(preprocess_sketch(specks, 64), preprocess_sketch(img, 64))


def test_wide_strokes_close_together_keep_their_gap():
    # wide soft strokes have a faint halo; joined to the ink it would merge lines drawn close
    # together, so only a one-pixel pen gets the faint pixels
    big = np.full((800, 800), 255, np.uint8)
    for x in (380, 412):  # 3.5 px wide and 4.5 px apart at 200 px, blurred
        cv2.line(big, (x, 100), (x, 700), 0, 14, cv2.LINE_AA)
    img = cv2.GaussianBlur(cv2.resize(big, (200, 200), interpolation=cv2.INTER_AREA), (0, 0), 1.5)
    out = preprocess_sketch(img, 160) < 128
    count, _ = cv2.connectedComponents(out.astype(np.uint8), connectivity=8)
    assert count - 1 == 2


def photo_sized_drawing(side, pen):
    """A container-like drawing on a (side, 3/4 side) sheet with paper grain."""
    img = np.full((side, side * 3 // 4), 255, np.uint8)
    s = side / 400
    cv2.ellipse(img, (int(150 * s), int(80 * s)), (int(80 * s), int(20 * s)), 0, 0, 360, 0, pen, cv2.LINE_AA)
    pts = (np.array([[70, 80], [40, 250], [100, 350], [200, 350], [260, 250], [230, 80]]) * s).astype(np.int32)
    cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, 0, pen, cv2.LINE_AA)
    grain = np.random.default_rng(side + pen).normal(0, 6, img.shape)
    return np.clip(img + grain, 0, 255).astype(np.uint8)


@pytest.mark.parametrize("side,pen", [(2400, 1), (2400, 7)])
def test_a_photo_sized_sketch_is_reduced_first_and_prepares_alike(side, pen):
    from shapefam.sketch2pm.agreement import chamfer_distance

    img = photo_sized_drawing(side, pen)
    bounded = preprocess_sketch(img, 128)
    full = preprocess_sketch(img, 128, bound_input=False)
    # measured: 0.0003-0.0004 of the side (a twentieth of a pixel) for pens of 1-9 px at 2-4k px
    assert chamfer_distance(bounded, full) < 0.002
    count, _ = cv2.connectedComponents((bounded < 128).astype(np.uint8), connectivity=8)
    assert count - 1 == 1  # even a one-pixel pen, a quarter as dark once reduced, stays whole


def test_an_input_within_the_bound_prepares_exactly_as_unbounded():
    from shapefam.sketch2pm.preprocess import UNBOUNDED_SIDE

    for pen in (3, 40):  # thin and marker strokes alike
        img = photo_sized_drawing(UNBOUNDED_SIDE, pen)  # the bound at 64-256 px output
        assert np.array_equal(preprocess_sketch(img, 64), preprocess_sketch(img, 64, bound_input=False))


def test_load_grayscale_bounds_the_side_by_a_whole_factor_and_decodes_jpeg_reduced(tmp_path):
    from PIL import Image

    from shapefam.sketch2pm.preprocess import load_grayscale

    img = photo_sized_drawing(2001, 5)  # 2001 x 1500: factor 2 with one padded row
    g = load_grayscale(img, max_side=1024)
    assert g.shape == (1001, 750) and g.dtype == np.float32
    assert abs(g.mean() - img.mean() / 255) < 2e-3  # an area average keeps the tone
    Image.fromarray(img).save(tmp_path / "photo.jpg", quality=90)
    j = load_grayscale(tmp_path / "photo.jpg", max_side=500)
    assert 250 <= max(j.shape) <= 500 and abs(j.mean() - g.mean()) < 0.01
    assert load_grayscale(tmp_path / "photo.jpg").shape == img.shape  # no bound: full size


def test_sixteen_bit_images_are_read_on_their_own_scale():
    from shapefam.sketch2pm.preprocess import load_grayscale

    img = drawing((150, 150), (20, 20), 1.0, 2)[..., 0].astype(np.uint16) * 257  # 0..65535
    g = load_grayscale(img)
    assert g.min() == 0.0 and g.max() == 1.0
    assert np.array_equal(preprocess_sketch(img, 48), preprocess_sketch((img // 257).astype(np.uint8), 48))


def test_a_large_marker_drawing_is_thinned_coarser_and_prepares_like_a_thin_pen():
    from shapefam.sketch2pm.agreement import chamfer_distance
    from shapefam.sketch2pm.preprocess import THICK_STROKE, _thin_enough, stroke_width

    marker = photo_sized_drawing(3000, 60)  # strokes 13 px wide at the 512 px working side
    thin = photo_sized_drawing(400, 1)
    # measured: 0.00065 of the side (0.00059 read at full size, four times slower)
    assert chamfer_distance(preprocess_sketch(marker, 128), preprocess_sketch(thin, 128)) < 0.002
    square = np.zeros((512, 512), bool)
    cv2.circle(square.view(np.uint8), (256, 256), 180, 1, 13)
    assert stroke_width(square) > THICK_STROKE
    assert _thin_enough(square, 128).shape == (256, 256)  # no smaller than twice the output
    cv2.circle(square.view(np.uint8), (256, 256), 180, 0, 13)
    cv2.circle(square.view(np.uint8), (256, 256), 180, 1, 2)  # 3 px wide
    assert _thin_enough(square, 128) is square  # thin strokes: thinned where they are


def test_ink_mask_reads_uint8_as_that_image_over_255():
    from shapefam.sketch2pm.preprocess import ink_mask

    img = cv2.GaussianBlur(drawing((120, 120), (10, 10), 1.0, 1)[..., 0], (0, 0), 0.8)  # soft 1-px pen
    assert np.array_equal(ink_mask(img), ink_mask(img.astype(np.float32) / 255.0))
    with pytest.raises(InputError, match="uint8"):
        ink_mask(img.astype(np.uint16))
