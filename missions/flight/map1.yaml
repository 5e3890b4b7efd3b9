# Flight variant of missions/map1.yaml: the paper's obstacles, with margins for a real vehicle.
# safety_margin_m: the distance the vehicle must keep from every obstacle (the inflated obstacles);
# flight.corridor_m: how far it may stray from the planned path (measured on PX4 and ArduPilot SITL,
# docs/benchmarks.md); plans keep corridor_m of clearance beyond the safety margin. Map 1's 1.5 m gap
# between its front obstacle and wall needs safety_margin_m + corridor_m < 0.75.
# Paper (Sharma et al.), Tables 2-3: Map 1. Typo in obstacle 1 fixed (docs/algorithm.md, "Maps (Tables 2-4)").
name: map1-flight
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0}
bounds:
  min: [0, -5, 0]
  max: [10, 20, 6]
grid: {step_m: 0.25}
safety_margin_m: 0.1
flight: {corridor_m: 0.6}
cost: {k1: 1.0, k2: 1.0, k3: 80.0, fuel: length}
planner: {algorithm: mgso, population: 25, iterations: 40, seed: 1}
obstacles:
- type: box
  min: [0, 2, 0]
  max: [10, 2.5, 1.5]
- type: box
  min: [0, 2, 4]
  max: [10, 2.5, 6]
- type: box
  min: [0, 2, 1.5]
  max: [3, 2.5, 4.5]
- type: box
  min: [7, 2, 1.5]
  max: [10, 2.5, 4.5]
- type: box
  min: [3, 0, 2.4]
  max: [7, 0.5, 4.5]
- type: box
  min: [0, 15, 0]
  max: [10, 20, 1]
- type: box
  min: [0, 15, 1]
  max: [10, 16, 3.5]
- type: box
  min: [0, 18, 4.5]
  max: [10, 19, 6]
start: [0, -4, 1]
goal: [2, 17, 3]
vehicle: {cruise_speed_m_s: 2.0, max_speed_m_s: 3.0, max_accel_m_s2: 2.0, acceptance_radius_m: 0.5}
mission: {end: rtl, autopilot: px4}
