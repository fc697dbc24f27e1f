map: {geotiff: ../../../../missions/maps/canberra_dsm.tif, values: height, file: x.map}
start: [110, 10]
goal: [40, 80]
