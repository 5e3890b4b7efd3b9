# Flight variant of missions/map1.yaml (the paper's obstacles unchanged) for 'uavgso fly', offboard or --mode auto.
# safety_margin_m: clearance for the vehicle's body; flight.corridor_m: how far the flown track may stray from
# the planned path (plans keep both). Their sum must stay below 0.75 m: the map's gaps are 1.5 m wide.
# See docs/auto-flight.md for the deviations measured on PX4 and ArduPilot SITL.
name: map1-flight
home: {lat_deg: 47.397742, lon_deg: 8.545594, alt_amsl_m: 488.0}
bounds:
  min: [0, -5, 0]
  max: [10, 20, 6]
grid: {step_m: 0.25}
safety_margin_m: 0.15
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
flight: {corridor_m: 0.55}
