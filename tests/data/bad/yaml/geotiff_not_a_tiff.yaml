map: {geotiff: ../geo/not_a_tiff.tif, values: obstacle}
start: [0, 0]
goal: [2, 2]
