"""Shared builders and strategies for the mission tests."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
from hypothesis import strategies as st

from bcaca_mav.config import ORIGIN_CORNERS, GeoConfig, MissionConfig, VehicleConfig, load_mission
from bcaca_mav.grid import GridMap, from_rows
from bcaca_mav.planning.exact import plan_exact
from bcaca_mav.planning.moves import MoveRules
from bcaca_mav.planning.params import ExactParams

MISSIONS = Path(__file__).resolve().parents[2] / "missions"

CANBERRA = GeoConfig(origin_lat_deg=-35.363261, origin_lon_deg=149.165230, origin_alt_m=584.0,
                     cell_size_m=10.0)


def config_for(grid: GridMap, start, goal, *, rules: MoveRules | None = None,
               geo: GeoConfig | None = CANBERRA, vehicle: VehicleConfig | None = None,
               rally=(), any_angle: bool = True) -> MissionConfig:
    rules = rules or MoveRules()
    vehicle = vehicle or VehicleConfig(max_turn_deg=float(rules.max_turn_deg))
    return MissionConfig(source="test.yaml", grid=grid, start=tuple(start), goal=tuple(goal), rules=rules,
                         planner="exact", params=ExactParams(), seed=None, geo=geo, vehicle=vehicle,
                         rally=tuple(rally), any_angle=any_angle)


def rows_config(rows: list[str], start, goal, **kw) -> MissionConfig:
    return config_for(from_rows(rows), start, goal, **kw)


def bundled(name: str = "paper_concave", **vehicle_changes) -> tuple[MissionConfig, object]:
    """A bundled mission (exact planner, so deterministic) and its plan."""
    config = load_mission(MISSIONS / f"{name}.yaml", planner="exact")
    if vehicle_changes:
        config = replace(config, vehicle=replace(config.vehicle, **vehicle_changes))
    return config, plan_exact(config.grid, config.start, config.goal, config.rules)


@st.composite
def grids(draw, min_side: int = 3, max_side: int = 12) -> GridMap:
    rows = draw(st.integers(min_side, max_side))
    cols = draw(st.integers(min_side, max_side))
    density = draw(st.sampled_from([0.0, 0.1, 0.2, 0.3, 0.45]))
    seed = draw(st.integers(0, 2**32 - 1))
    free = np.random.default_rng(seed).random((rows, cols)) >= density
    return GridMap(free, name="hyp")


@st.composite
def geos(draw) -> GeoConfig:
    return GeoConfig(
        origin_lat_deg=draw(st.floats(-70, 70)),
        origin_lon_deg=draw(st.floats(-180, 180)),
        origin_alt_m=draw(st.floats(-100, 3000)),
        origin_at=draw(st.sampled_from(ORIGIN_CORNERS)),
        cell_size_m=draw(st.sampled_from([1.0, 2.5, 10.0, 50.0])),
        rotation_deg=draw(st.floats(-360, 360)),
    )


def point_in_polygons(points: np.ndarray, rings) -> np.ndarray:
    """Even-odd test of (y, x) points against rings of (y, x) vertices; True if in any."""
    inside_any = np.zeros(len(points), dtype=bool)
    py, px = points[:, 0], points[:, 1]
    for ring in rings:
        ring = np.asarray(ring, dtype=float)
        inside = np.zeros(len(points), dtype=bool)
        for (y1, x1), (y2, x2) in zip(ring, np.roll(ring, -1, axis=0)):
            crosses = (y1 > py) != (y2 > py)
            with np.errstate(divide="ignore", invalid="ignore"):
                x_at = x1 + (py - y1) * (x2 - x1) / (y2 - y1)
            inside ^= crosses & (px < x_at)
        inside_any |= inside
    return inside_any
