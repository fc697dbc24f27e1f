# No-fly zones and buildings (GeoJSON, WGS84) rasterised onto a 10 m grid in their
# UTM zone, which covers them all with padding_m around. Buildings (features with
# height_m) block only where the vehicle cannot clear them by clearance_m.
map:
  geojson: maps/canberra_zones.geojson
  cell_size_m: 10
  padding_m: 60
  clearance_m: 10
  ground_alt_m: 584
start: {lat_deg: -35.363261, lon_deg: 149.165230}
goal: {lat_deg: -35.3555, lon_deg: 149.1745}
moves:
  max_turn_deg: 90
planner:
  name: bcaca
  seed: 1
vehicle:
  firmware: ardupilot
  type: copter
  takeoff_alt_m: 20
  cruise_alt_m: 30
  cruise_speed_m_s: 10
  end_action: LAND
