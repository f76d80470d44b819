"""The colour split and the grown saliency gate of the detector (issues #14, #20)."""

import numpy as np
import pytest

from camproj import _core
from camproj.perception.colour_split import ColourSplitParams, colour_split, opponency
from camproj.perception.detect import grown_regions, reference_kernels

RED, BLUE, BEIGE = (200, 40, 30), (30, 70, 190), (190, 170, 140)


def _frame(h=120, w=160):
    return np.full((h, w, 3), BEIGE, np.uint8)


def test_opponency_is_zero_on_grey_and_the_same_in_light_and_shade():
    px = np.array([[128, 128, 128], [200, 40, 30], [100, 20, 15]], np.uint8)
    o = opponency(px)
    assert np.allclose(o[0], 0.0, atol=1e-6)
    assert np.allclose(o[1], o[2], atol=0.02)  # one red face lit, one in half the light
    assert o[1, 0] > 1.0  # red: R - G large


def test_two_touching_objects_of_different_colours_are_cut_and_one_shaded_object_is_not():
    rgb = _frame()
    labels = np.zeros(rgb.shape[:2], np.int32)
    rgb[20:80, 20:70] = RED
    rgb[20:80, 70:120] = BLUE
    rgb[20:50, 70:120] = (15, 35, 95)  # the blue object's face in shade: the same hue
    labels[20:80, 20:120] = 1
    # a second region: one red object, one face lit and one in shade
    rgb[90:115, 20:120] = RED
    rgb[90:115, 70:120] = (100, 20, 15)
    labels[90:115, 20:120] = 2
    out, n = colour_split(labels, 2, rgb, 150, ColourSplitParams())
    assert n == 3
    left, right = out[50, 40], out[50, 100]
    assert left != right and left > 0 and right > 0
    assert len(np.unique(out[20:80, 20:70])) == 1 and len(np.unique(out[20:80, 70:120])) == 1
    assert len(np.unique(out[90:115, 20:120])) == 1  # the shaded object stays whole


def test_a_colour_patch_below_the_area_threshold_does_not_split_a_region():
    rgb = _frame()
    labels = np.zeros(rgb.shape[:2], np.int32)
    rgb[20:80, 20:120] = RED
    rgb[40:50, 40:50] = BLUE  # a 100-pixel label on the object
    labels[20:80, 20:120] = 1
    out, n = colour_split(labels, 1, rgb, 150, ColourSplitParams())
    assert n == 1 and (out[20:80, 20:120] == 1).all()


@pytest.mark.parametrize("kernels", [_core, reference_kernels()], ids=["core", "numpy"])
def test_grown_regions_keep_whole_disparity_regions_holding_a_gated_pixel(kernels):
    H, W = 96, 128
    disp = np.zeros((H, W), np.float32)
    disp[10:60, 10:60] = 1.2  # an object whose saliency covers only part of it
    disp[70:90, 80:120] = 1.1  # a region with no salient pixel (a flat cable, say)
    gated = np.zeros((H, W), np.int32)
    gated[20:40, 20:40] = 1
    thresholded = np.zeros((H // 4, W // 4), bool)
    out, n = grown_regions(gated, 1, thresholded, disp, 150, kernels)
    assert n == 1
    assert (out[10:60, 10:60] == 1).all() and (out[70:90, 80:120] == 0).all()
    empty, m = grown_regions(np.zeros_like(gated), 0, thresholded, disp, 150, kernels)
    assert m == 0 and not empty.any()
