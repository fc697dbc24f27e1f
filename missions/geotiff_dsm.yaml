# A surface-height raster (GeoTIFF, UTM 55S) around the ArduPilot SITL home at CMAC.
# Its CRS and transform place the grid on Earth: no geo section. Cells whose surface
# stands within clearance_m of the flight altitude (cruise_alt_m above the ground at
# the start) are obstacles; cells without data are too. The no-fly zones and tall
# buildings of the GeoJSON file are burnt onto the same grid.
map:
  geotiff: maps/canberra_dsm.tif
  values: height
  clearance_m: 10
  no_fly: [maps/canberra_zones.geojson]
start: {lat_deg: -35.363261, lon_deg: 149.165230}   # the start cell: SITL's home
goal: [40, 80]                     # inside the horseshoe ridge, which opens to the south-west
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
