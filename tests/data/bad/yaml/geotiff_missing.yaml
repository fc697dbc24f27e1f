map: {geotiff: ../geo/nowhere.tif, values: obstacle}
start: [0, 0]
goal: [2, 2]
