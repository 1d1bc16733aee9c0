# The paper's study as a sweep: Table 1's four abrasive cases on 5 independent samples, at
# the paper's P̄ and V̄ plus one lower pressure and the nominal velocity.
workdir: work/sweep
scene: pipelines/sweep-scene.json
seeds: [1, 2, 3, 4, 5]
cases:
  - {name: DiscreteBig, grains: 6, sphere_diameter: 4.0}
  - {name: LayerOfLittle, grains: 39, sphere_diameter: 2.0}
  - {name: DiscreteLittle, grains: 19, sphere_diameter: 2.0}
  - {name: LayerOfBig, grains: 24, sphere_diameter: 4.0}
pressures: [7e-6, 3e-6]
velocities: [1e-2, 3e-4]
compact_pressure: 7e-6
abrade_stop: "--until-time 30000"
checkpoint_every: 20000
threads: 2
abrade_minutes: 600
