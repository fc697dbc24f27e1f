map: {geotiff: ../geo/no_crs.tif, values: obstacle}
start: [0, 0]
goal: [2, 2]
