"""The builder's local frame: cells on a flat grid there, and its geometry that
of the mission's latitudes/longitudes within the bend of the map and the rounding."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from bcaca_mav.mission.build import (
    E7_ROUNDING_M,
    TURN_TOLERANCE_DEG,
    leg_bearings_deg,
    leg_lengths_m,
    rounding_tolerance_deg,
    turn_angles_deg,
)
from bcaca_mav.mission.enu import EnuPath
from bcaca_mav.mission.obstacles import cell_xy

from .support import CANBERRA, geos


def test_cell_centres_lie_on_the_grid_turned_by_the_rotation():
    cells = [(0, 0), (0, 3), (3, 6), (6, 6)]
    path = EnuPath.from_cells(cells, replace(CANBERRA, rotation_deg=33.0), (10, 10))
    assert path.leg_lengths_m() == pytest.approx([30.0, 30 * math.sqrt(2), 30.0], abs=1e-9)
    assert path.turn_angles_deg() == pytest.approx([45.0, 45.0], abs=1e-9)
    # The grid's right is 33 + 90 degrees; down-right and down follow it.
    assert path.leg_bearings_deg() == pytest.approx([123.0, 168.0, 213.0], abs=1e-9)


def test_map_metres_and_cells_are_the_same_points():
    cells = np.array([(0, 0), (2.5, 1), (7, 3.25)])
    geo = replace(CANBERRA, origin_at="center", rotation_deg=-71.0)
    by_cells = EnuPath.from_cells(cells, geo, (8, 8))
    by_xy = EnuPath.from_map_xy(cell_xy(cells, geo.cell_size_m), geo, (8, 8))
    assert by_xy.east_m == pytest.approx(by_cells.east_m, abs=1e-9)
    assert by_xy.north_m == pytest.approx(by_cells.north_m, abs=1e-9)


def test_paths_join_only_in_one_frame():
    a = EnuPath.from_cells([(0, 0), (0, 1)], CANBERRA, (3, 3))
    b = EnuPath.from_cells([(2, 2)], CANBERRA, (3, 3))
    joined = a.then(b)
    assert len(joined) == 3 and joined.north_m[-1] == b.north_m[0]
    with pytest.raises(ValueError, match="different origins"):
        a.then(EnuPath.from_cells([(2, 2)], replace(CANBERRA, rotation_deg=1.0), (3, 3)))
    with pytest.raises(ValueError, match="read-only"):
        a.east_m[0] = 1.0


@st.composite
def local_paths(draw) -> EnuPath:
    shape = (draw(st.integers(3, 200)), draw(st.integers(3, 200)))
    cell = st.tuples(st.integers(0, shape[0] - 1), st.integers(0, shape[1] - 1))
    cells = draw(st.lists(cell, min_size=3, max_size=8))
    assume(all(a != b for a, b in zip(cells, cells[1:])))
    return EnuPath.from_cells(cells, draw(geos()), shape)


@settings(max_examples=300, deadline=None)
@given(local_paths())
def test_the_local_frame_measures_what_the_items_latitudes_and_longitudes_do(path):
    # Maps up to 14 km across, anywhere between 70 degrees south and north.
    x, y = path.to_e7()
    lat, lon, alt = x / 1e7, y / 1e7, path.geo.origin_alt_m
    lengths = path.leg_lengths_m()
    # Each end moves by at most E7_ROUNDING_M; the flat map is a few millionths longer or shorter.
    assert np.all(np.abs(lengths - leg_lengths_m(lat, lon, alt)) <= 2 * E7_ROUNDING_M + 1e-5 * lengths)
    # The map's bend (below TURN_TOLERANCE_DEG) and the rounding.
    slack = TURN_TOLERANCE_DEG + rounding_tolerance_deg(lengths[:-1], lengths[1:])
    assert np.all(np.abs(path.turn_angles_deg() - turn_angles_deg(lat, lon, alt)) <= slack)
    # A bearing is measured from the north at the leg's start: that turns away from the
    # origin's north by the meridians' convergence, about the longitude apart times sin(lat).
    apart = np.radians((lon[:-1] - path.geo.origin_lon_deg + 180.0) % 360.0 - 180.0)
    convergence = np.degrees(np.abs(apart * np.sin(np.radians(lat[:-1]))))
    off = (path.leg_bearings_deg() - leg_bearings_deg(lat, lon, alt) + 180.0) % 360.0 - 180.0
    assert np.all(np.abs(off) <= convergence + TURN_TOLERANCE_DEG + np.degrees(2 * E7_ROUNDING_M / lengths))
