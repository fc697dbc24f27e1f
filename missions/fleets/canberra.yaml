# A fleet over the sample DSM around CMAC: one mission a vehicle, planned in parallel
# with `bcaca-mav plan-batch missions/fleets/canberra.yaml -o fleet-out`. Each entry
# starts from the base mission and replaces the keys it gives.
base: ../geotiff_dsm.yaml
missions:
  - {name: ridge, goal: [40, 80]}
  - {name: town-east, goal: [85, 110]}
  - {name: north-west, goal: [5, 5]}
  - {name: helipad, start: [100, 100], goal: [30, 10]}
  - {name: creek, start: [60, 5], goal: [12, 66]}
  - name: zones-only
    mission: ../geojson_zones.yaml
    planner: {name: exact}
