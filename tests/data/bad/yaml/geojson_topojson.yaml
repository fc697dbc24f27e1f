map: {geojson: ../geo/topojson.geojson, cell_size_m: 10}
start: [0, 0]
goal: [2, 2]
