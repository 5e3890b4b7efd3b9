name: fenced-site
home:
  lat_deg: 47.397742
  lon_deg: 8.545594
  alt_amsl_m: 488.0
obstacles_from:
- geojson: buildings.geojson
  height_property: height
- geojson: nofly.geojson
  kind: no_fly
- plan_fence: site.plan
start:
  lat_deg: 47.39774200000001
  lon_deg: 8.545594
  height_m: 10.0
goal:
  lat_deg: 47.39774196939086
  lon_deg: 8.548243164225145
  height_m: 12.0
bounds: auto
altitude:
  min_height_m: 5.0
  max_height_m: 60.0
grid:
  step_m: 1.0
safety_margin_m: 1.0
vehicle:
  cruise_speed_m_s: 5.0
  max_speed_m_s: 6.0
  max_accel_m_s2: 2.0
  acceptance_radius_m: 1.0
