map: {geotiff: ../../../../missions/maps/canberra_dsm.tif, values: height}
start: [110, 10]
goal: [40, 80]
geo: {origin: {lat_deg: -35.36, lon_deg: 149.16}}
