# Across Berlin Prenzlauer Berg: 466 real buildings (OpenStreetMap-derived, (c) OpenStreetMap contributors,
# ODbL 1.0: see README.md beside this file), start and goal as coordinates at opposite corners of the site.
name: berlin-prenzlauer-berg
home: {lat_deg: 52.5397, lon_deg: 13.4200, alt_amsl_m: 40.0}
obstacles_from:
  - {geojson: berlin-prenzlauer-berg-buildings.geojson, height_property: height, default_height_m: 10}
start: {lat_deg: 52.53605, lon_deg: 13.41355, height_m: 10}
goal: {lat_deg: 52.54330, lon_deg: 13.42640, height_m: 20}
bounds: auto
altitude: {min_height_m: 5, max_height_m: 120}
grid: {step_m: 1.0}
safety_margin_m: 1.0
vehicle: {cruise_speed_m_s: 10.0, max_speed_m_s: 12.0, max_accel_m_s2: 3.0, max_jerk_m_s3: 4.0,
          max_climb_m_s: 3.0, max_descent_m_s: 1.5, acceptance_radius_m: 2.0}
mission: {end: rtl, autopilot: px4, fence: true}
