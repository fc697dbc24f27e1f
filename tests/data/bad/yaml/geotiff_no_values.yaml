map: {geotiff: ../geo/oblong.tif}
start: [0, 0]
goal: [2, 2]
