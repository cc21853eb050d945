# The emulation's robustness table (issue 9, item 7): every cell of satellite mass x push scale x
# scenario x push direction, 300 s each, 96 runs, on the compiled Master and robot FMUs in the
# runtime's fast mode (about 15 s of one core per run).
#
#   zerog campaign diagrams/campaigns/robustness.yaml -o out/robustness
#   zerog campaign --report out/robustness          (report.md: every cell's verdict, tables, figures)
#
# A push direction turns every push of the scenario (the force and moment pulses, and the
# combined hand push at the end) about the world axis (1, 1, 1) by 0, 120 or 240 degrees: the
# cyclic permutations of x, y, z, so the pushes keep the sizes the scenarios chose for the
# Titan II's workspace; the push scale multiplies them all. `nominal` is a parameter's own value
# in the scenario's diagram.
#
# The figures are issue 9's honest ones (metrics.json of `zerog experiment`, defined there); the
# workspace guard's event is read from the Master's outputs guard_mode, guard_reason and
# guard_event_step where the Master has them (optional: left empty otherwise). A cell passes
# when it meets every goal, or when the workspace guard ended the emulation with a logged event.
campaign: robustness
description: "the zero-g emulation across satellites, pushes and directions (issue 9, item 7): emulation, tracking, drift, chattering, the workspace guard"
run:
  experiment: [impulsive, smooth]
  duration: 300 s
  timeout: 20 min                      # wall time of one run (about 15 s of a free core)
  set:
    scenario.force: push_scale * (direction @ nominal)
    scenario.moment: push_scale * (direction @ nominal)
    scenario.combined: >-
      push_scale * [(direction @ nominal[1:3])[1], (direction @ nominal[1:3])[2], (direction @ nominal[1:3])[3],
      (direction @ nominal[4:6])[1], (direction @ nominal[4:6])[2], (direction @ nominal[4:6])[3]]
space:
  grid:
    master.satellite_mass: {values: [50, 150, 300, 1000], unit: kg}
    push_scale: [0.5, 1, 2, 3]
    direction:
      cases:
        xyz: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
        zxy: [[0, 0, 1], [1, 0, 0], [0, 1, 0]]
        yzx: [[0, 1, 0], [0, 0, 1], [1, 0, 0]]
figures:
  emulation_linear: {metric: emulation_error_linear}
  emulation_angular: {metric: emulation_error_angular}
  emulation: {metric: emulation_error}                          # kinetic-energy weighted
  attitude_end_deg: {metric: attitude_error_end_deg}
  position_end_m: {metric: position_error_end_m}
  attitude_floor_deg: {metric: attitude_error_floor_deg}        # what the JR3's noise alone leaves (RMS)
  position_floor_m: {metric: position_error_floor_m}
  velocity_tracking: {metric: velocity_tracking_error}          # measured rates, as the controllers use them
  velocity_tracking_sensors: {metric: velocity_tracking_error_measured}
  torque_tracking: {metric: torque_tracking_error}
  torque_tracking_last_60_s: {metric: last_60_s.torque_tracking_error}
  torque_tracking_dynamic: {metric: torque_tracking_error_dynamic}
  valve_reversals_per_s: {metric: valve_reversals_per_s}
  estimates_at_bound: {metric: estimates_at_bound}
  joint_limit_margin_deg: {metric: joint_limit_margin_deg}
  guard_step: {signal: guard_event_step, reduce: final, optional: true}   # -1: never triggered
  guard_reason: {signal: guard_reason, reduce: final, optional: true}
  guard_s: {signal: guard_mode, reduce: time_above, threshold: 0.5, optional: true}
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
  worst: {figure: emulation_linear, count: 12}
  tables:
    - {rows: master.satellite_mass, columns: push_scale, figure: goals_met, aggregate: mean}
    - {rows: master.satellite_mass, columns: push_scale, figure: emulation_linear, aggregate: max}
    - {rows: master.satellite_mass, columns: push_scale, figure: emulation_angular, aggregate: max}
    - {rows: master.satellite_mass, columns: push_scale, figure: torque_tracking, aggregate: max}
    - {rows: master.satellite_mass, columns: push_scale, figure: joint_limit_margin_deg, aggregate: min}
    - {rows: direction, columns: scenario, figure: emulation_linear, aggregate: max}
