map: {rows: ['...', '...', '...']}
start: {lat_deg: -35.36, lon_deg: 149.16}
goal: [2, 2]
