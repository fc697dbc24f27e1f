# A fixed-wing mission into a walled landing field: 50 m cells (1.5 x 1.2 km),
# a runway at the start heading east, a field in the north-east closed by tree
# lines on every side but a gap in the west. It cruises at 120 m: no straight
# final approach of 1370 m (5 deg from 120 m) fits inside the field, so the plane
# lands by a loiter-down: DO_LAND_START, NAV_LOITER_TO_ALT on an 80 m circle
# (WP_LOITER_RAD) tangent to the final leg, down to 10 m, then NAV_LAND 114 m on.
map:
  rows:
    - ".............................."
    - "..................###########."
    - "..................#.........#."
    - "..................#.........#."
    - "..................#.........#."
    - "......##..........#.........#."
    - "..................#.........#."
    - "............................#."
    - "............................#."
    - "............................#."
    - "..................#.........#."
    - "..................###########."
    - ".............................."
    - ".............................."
    - ".............................."
    - "........##...................."
    - "........##...................."
    - ".............................."
    - "....................##........"
    - ".............................."
    - ".............................."
    - ".............................."
    - ".............................."
    - ".............................."
start: [21, 1]
goal: [4, 24]
start_heading: E
moves:
  max_turn_deg: 90
planner:
  name: exact
geo:
  origin: {lat_deg: -35.363261, lon_deg: 149.165230, alt_m: 584.0}
  origin_at: top-left
  cell_size_m: 50.0
vehicle:
  firmware: ardupilot
  type: plane
  cruise_alt_m: 120.0
  takeoff_alt_m: 40.0
  clearance_margin_m: 20.0
  end_action: LAND
