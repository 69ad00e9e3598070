"""The fovea of thesis §5.2 against a direct, block-by-block computation."""

import numpy as np
import pytest

from cambio.vision import fovea as fv


def direct_fovea(window: np.ndarray) -> np.ndarray:
    """Reference: crop the central 32·f window, then the mean of every f×f block, one by one."""
    out = np.zeros((4, 32, 32))
    for level, f in enumerate((8, 4, 2, 1)):
        lo = (256 - 32 * f) // 2
        crop = window[lo : lo + 32 * f, lo : lo + 32 * f]
        for i in range(32):
            for j in range(32):
                out[level, i, j] = np.mean(crop[i * f : (i + 1) * f, j * f : (j + 1) * f])
    return out


def synthetic_windows() -> dict[str, np.ndarray]:
    v, u = np.mgrid[0:256, 0:256].astype(float)
    return {
        "gradient_u": u,
        "gradient_uv": 3.0 * u - 2.0 * v + 7.0,
        "checkerboard_3": ((u // 3 + v // 3) % 2) * 255.0,
        "checkerboard_1": (u + v) % 2,
        "quadratic": (u - 128.0) ** 2 + 0.5 * v,
    }


@pytest.mark.parametrize("name", list(synthetic_windows()))
def test_levels_equal_direct_computation(name):
    window = synthetic_windows()[name]
    np.testing.assert_array_equal(fv.fovea(window), direct_fovea(window))


def test_level_geometry_on_a_known_gradient():
    v, u = np.mgrid[0:256, 0:256].astype(float)
    levels = fv.fovea(u)
    # level k covers the central 32·f columns, block j has its mean at lo + f·j + (f − 1)/2
    for level, f in enumerate(fv.FACTORS):
        lo = (256 - 32 * f) // 2
        expected = lo + f * np.arange(32) + (f - 1) / 2
        np.testing.assert_array_equal(levels[level, 0], expected)
    np.testing.assert_array_equal(levels[3], u[112:144, 112:144])


def test_checkerboard_of_period_one_averages_to_half_below_the_top_level():
    v, u = np.mgrid[0:256, 0:256]
    levels = fv.fovea(((u + v) % 2).astype(float))
    assert np.all(levels[:3] == 0.5)
    assert set(np.unique(levels[3])) == {0.0, 1.0}


def test_attention_window_is_centred_and_pads_with_edges():
    v, u = np.mgrid[0:300, 0:400].astype(float)
    img = u + 1000 * v
    win = fv.attention_window(img, center=(200, 150))
    assert win.shape == (256, 256)
    assert win[0, 0] == img[150 - 128, 200 - 128]
    assert win[128, 128] == img[150, 200]
    edge = fv.attention_window(img, center=(10, 10))
    assert edge[0, 0] == img[0, 0] and edge[128, 128] == img[10, 10]
    same = np.zeros((256, 256))
    assert fv.attention_window(same) is same


def test_binocular_fovea_of_rgb_images():
    left = np.full((256, 256, 3), 255, np.uint8)
    right = np.zeros((256, 256, 3), np.uint8)
    out = fv.binocular_fovea(left, right)
    assert out.shape == (2, 4, 32, 32) and out.dtype == np.float32
    np.testing.assert_allclose(out[0], 1.0, rtol=1e-6)
    assert np.all(out[1] == 0.0)


def test_bad_inputs_are_named():
    with pytest.raises(ValueError, match="256×256"):
        fv.fovea(np.zeros((128, 128)))
    with pytest.raises(ValueError, match="RGB"):
        fv.grey(np.zeros((4, 4)))
    with pytest.raises(ValueError, match="grey"):
        fv.attention_window(np.zeros((4, 4, 3)))
