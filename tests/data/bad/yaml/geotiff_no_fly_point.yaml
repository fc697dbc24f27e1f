map: {geotiff: ../../../../missions/maps/canberra_dsm.tif, values: height, no_fly: [../geo/point.geojson]}
start: [110, 10]
goal: [40, 80]
