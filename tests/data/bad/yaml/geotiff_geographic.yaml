map: {geotiff: ../geo/geographic.tif, values: obstacle}
start: [0, 0]
goal: [2, 2]
