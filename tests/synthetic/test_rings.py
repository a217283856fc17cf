"""Polygon rings as fillPoly contours (the renderer's ground textures), extracted once."""

import cv2
import numpy as np
from shapely.geometry import LineString, MultiPolygon, Polygon, box

from bimapper.synthetic.render import polygon_contours
from bimapper.synthetic.rings import RingSet


def _px(xy):
    return xy / 0.5  # 0.5 m texels, pixel centres at integers


def test_rings_of_every_part_and_hole_in_sixteenths_of_a_pixel_and_any_subset_in_its_order():
    holed = Polygon([(0, 0), (4, 0), (4, 4), (0, 4)], [[(1, 1), (1, 2), (2, 2), (2, 1)]])
    multi = MultiPolygon([box(10, 0, 11, 1), box(12, 0, 12.5, 0.25)])
    rings = RingSet([holed, None, LineString([(0, 0), (1, 1)]), multi, Polygon()])
    assert rings.ring_counts(np.arange(5)).tolist() == [2, 0, 0, 2, 0]
    outer, hole = rings.contours(_px, np.array([0]))
    assert outer.dtype == np.int32 and outer.tolist() == [[0, 0], [128, 0], [128, 128], [0, 128], [0, 0]]
    assert hole.tolist() == [[32, 32], [32, 64], [64, 64], [64, 32], [32, 32]]
    # a subset in the asked order: the multipolygon's two parts, then the holed square's two rings
    got = rings.contours(_px, np.array([3, 0]))
    assert [c[0].tolist() for c in got] == [[352, 0], [400, 0], [0, 0], [32, 32]]  # a box starts at (maxx, miny)
    assert rings.contours(_px, np.array([1, 2])) == [] and rings.contours(_px, np.array([], int)) == []
    # polygon_contours is RingSet over all its geometries; the fill honours the hole
    every = polygon_contours([holed, multi], _px)
    assert [c.tolist() for c in every] == [c.tolist() for c in rings.contours(_px)]
    canvas = np.zeros((10, 10), np.uint8)
    cv2.fillPoly(canvas, polygon_contours([holed], _px), 1, lineType=cv2.LINE_8, shift=4)
    assert canvas[6, 6] == 1 and canvas[3, 3] == 0  # inside the square, inside its hole
