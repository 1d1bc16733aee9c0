# A sweep small enough for a test: 2 seeds × 2 cases × 1 pressure × 2 velocities of the tiny
# 12 × 12 × 8 sample (~180 spheres), 1,500 abrasion steps each.
workdir: work/sweep-tiny
scene: tests/scenes/tiny.json
seeds: [1, 2]
cases:
  - {name: Big, grains: 1, sphere_diameter: 4.0}
  - {name: Little, grains: 3, sphere_diameter: 2.0}
pressures: [1e-5]
velocities: [1e-2, 2e-2]
compact_pressure: 1e-5
abrade_stop: "--steps 1500"
checkpoint_every: 500
threads: 1
abrade_minutes: 10
