map: {geojson: ../../../../missions/maps/canberra_zones.geojson}
start: [0, 0]
goal: [2, 2]
