# A fixed-wing mission: 50 m cells (1.5 x 1.2 km), a runway at the start heading
# east, a ridge with a gap and a mast field between it and the landing field in
# the north-east. ArduPlane's defaults: 22 m/s, turn radius 35 m (the L1 period
# of 15 s binds before the 65 deg bank limit), 260 m takeoff run, a 5 deg final
# approach from 40 m (457 m) and a 60 m rollout.
map:
  rows:
    - ".............................."
    - ".............................."
    - ".............................."
    - ".............................."
    - "........................##...."
    - "........................##...."
    - ".............................."
    - ".........#########............"
    - ".........#########............"
    - "................##............"
    - "................##......###..."
    - "................##......###..."
    - "................##............"
    - "..........#######............."
    - "..........#######............."
    - ".............................."
    - ".............................."
    - "...###........................"
    - "...###........................"
    - ".............................."
    - ".............................."
    - ".............................."
    - ".............................."
    - ".............................."
start: [21, 1]
goal: [2, 27]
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
  cruise_alt_m: 40.0
  takeoff_alt_m: 40.0
  clearance_margin_m: 20.0
  end_action: LAND
