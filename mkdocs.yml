site_name: bcaca-mav
site_description: UAV routes over grid maps with the Bayesian cellular ant colony algorithm, flyable waypoint missions, MAVLink upload and a bundled vehicle simulator
docs_dir: docs
nav:
  - Home: index.md
  - Planning and the colony: planning.md
  - Missions and files: missions.md
  - Real maps and fleets: real-maps.md
  - Vehicles and SITL: vehicles.md
  - The simulator: simulator.md
  - Reliability and security: reliability.md
  - Benchmarks: benchmarks.md
  - Development: development.md
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
