map: {geojson: ../../../../missions/maps/canberra_zones.geojson, cell_size_m: 10}
start: {lat_deg: -35.36, lon_deg: 149.16}
goal: {lat_deg: 51.5, lon_deg: -0.12}
