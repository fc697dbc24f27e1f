map: {geotiff: ../../../../missions/maps/canberra_dsm.tif, values: height}
start: [6, 102]
goal: [40, 80]
