# The 300 s figures of issue 9 are random variables: the rate sensors' and the JR3's noise
# integrate into the emulated spacecraft's momentum while it is pushed, and the drift that follows
# the last push grows with the time left. One run per noise seed (the plant's rate-sensor seed;
# the JR3 uses seed + 1) of each scenario at the shipped settings, 16 runs of 300 s (about 15 s
# of one core each): the spread of every figure, and which goals hold for every seed.
#
#   zerog campaign diagrams/campaigns/noise_seeds.yaml -o out/noise_seeds --report out/noise_seeds
campaign: noise_seeds
base: robustness.yaml
description: "issue 9's figures at 300 s over eight noise seeds of each scenario, the shipped settings"
space:
  grid:
    master.satellite_mass: {values: [150], unit: kg}
    push_scale: [1]
    direction:
      cases:
        xyz: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
    plant.noise_seed: [1, 2, 3, 4, 5, 6, 7, 8]
report:
  goals:                                                        # issue 9's, at 300 s
    - emulation_linear <= 0.05
    - emulation_angular <= 0.05
    - attitude_end_deg <= 2
    - position_end_m <= 0.02
    - velocity_tracking <= 0.10
    - torque_tracking <= 0.018
    - torque_tracking_last_60_s <= 0.018
    - estimates_at_bound <= 0.01
    - valve_reversals_per_s <= 1
    - joint_limit_margin_deg >= 0
  ended_by: {when: guard_step >= 0, label: the workspace guard}
  worst: {figure: attitude_end_deg, count: 8}
  tables:
    - {rows: plant.noise_seed, columns: scenario, figure: attitude_end_deg, aggregate: max}
    - {rows: plant.noise_seed, columns: scenario, figure: attitude_floor_deg, aggregate: max}
    - {rows: plant.noise_seed, columns: scenario, figure: position_end_m, aggregate: max}
    - {rows: plant.noise_seed, columns: scenario, figure: emulation_linear, aggregate: max}
    - {rows: plant.noise_seed, columns: scenario, figure: emulation_angular, aggregate: max}
    - {rows: plant.noise_seed, columns: scenario, figure: valve_reversals_per_s, aggregate: max}
