# A flight test map with room for a vehicle that knows its position only to a few decimetres (PX4 SIH states
# 0.29 m in ESTIMATOR_STATUS; Maps 1-3's 1.5 m gaps leave room for 0.75 m of margin + corridor, too little).
# A wall with a 4 m x 3 m window, then a block to fly around. safety_margin_m covers the stated accuracy,
# flight.corridor_m the tracking (docs/benchmarks.md); plans keep 1.0 m from every obstacle.
name: wide-flight
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0}
bounds:
  min: [0, -5, 0]
  max: [12, 20, 6]
grid: {step_m: 0.25}
safety_margin_m: 0.4
flight: {corridor_m: 0.6}
cost: {k1: 1.0, k2: 1.0, k3: 80.0, fuel: length}
planner: {algorithm: mgso, population: 25, iterations: 40, seed: 1}
obstacles:
- {type: box, min: [0, 2, 0], max: [4, 2.5, 6]}
- {type: box, min: [8, 2, 0], max: [12, 2.5, 6]}
- {type: box, min: [4, 2, 0], max: [8, 2.5, 1]}
- {type: box, min: [4, 2, 4], max: [8, 2.5, 6]}
- {type: box, min: [0, 9, 0], max: [6.5, 10, 6]}
start: [1.5, -3, 1.5]
goal: [5, 16, 2]
vehicle: {cruise_speed_m_s: 2.0, max_speed_m_s: 3.0, max_accel_m_s2: 2.0, acceptance_radius_m: 0.5}
mission: {end: rtl, autopilot: px4}
