# Flight variant of missions/map2.yaml (the paper's obstacles unchanged) for 'uavgso fly', offboard or --mode auto.
# safety_margin_m: clearance for the vehicle's body; flight.corridor_m: how far the flown track may stray from
# the planned path (plans keep both; the map's 2.1 m gaps allow a sum below 1.05 m).
# home: 1.5 m east and 1 m south of the paper map's home, so that a vehicle standing at that home (PX4 SIH's
# default home, 47.397742, 8.545594) stands 1.5 m west of the first wall, clear of it; at the paper's home it
# would stand 0.1 m from that wall, inside it once inflated. See docs/auto-flight.md.
name: map2-flight
home: {lat_deg: 47.397733, lon_deg: 8.5456139, alt_amsl_m: 488.0}
bounds:
  min: [0, 0, 0]
  max: [20, 5, 6]
grid: {step_m: 0.25}
safety_margin_m: 0.15
cost: {k1: 1.0, k2: 1.0, k3: 80.0, fuel: length}
planner: {algorithm: mgso, population: 25, iterations: 40, seed: 1}
obstacles:
- type: box
  min: [3.1, 0, 2.1]
  max: [3.9, 5, 6]
- type: box
  min: [9.1, 0, 2.1]
  max: [9.9, 5, 6]
- type: box
  min: [15.1, 0, 2.1]
  max: [15.9, 5, 6]
- type: box
  min: [0.1, 0, 0]
  max: [0.9, 5, 3.9]
- type: box
  min: [6.1, 0, 0]
  max: [6.9, 5, 3.9]
- type: box
  min: [12.1, 0, 0]
  max: [12.9, 5, 3.9]
- type: box
  min: [18.1, 0, 0]
  max: [18.9, 5, 3.9]
start: [0, 1, 5]
goal: [19, 1, 5]
vehicle: {cruise_speed_m_s: 2.0, max_speed_m_s: 3.0, max_accel_m_s2: 2.0, acceptance_radius_m: 0.5}
mission: {end: rtl, autopilot: px4}
flight: {corridor_m: 0.85}
