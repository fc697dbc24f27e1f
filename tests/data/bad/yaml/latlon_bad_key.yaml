map: {geojson: ../../../../missions/maps/canberra_zones.geojson, cell_size_m: 10, padding_m: 60}
start: {lat: -35.363261, lon_deg: 149.165230}
goal: [2, 2]
