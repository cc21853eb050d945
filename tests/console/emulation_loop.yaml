# The console tests' reference for the live emulation: the shipped Master and simulated robot
# (diagrams/master.yaml, diagrams/plant.yaml) closed in one diagram with no external push, as the
# runtime runs them as two FMUs (plant -> master -> plant, signal order: no step of delay).
diagram: emulation_loop
description: "Master + simulated Titan II in closed loop, no external wrench"
step: 1 ms
outputs:
  q:     {width: 6, unit: rad}
  w:     {width: 6, unit: rad/s}
  tauI:  {width: 6, unit: N m}
  u:     {width: 6}
  tauId: {width: 6, unit: N m}
blocks:
  still:  {type: Constant, params: {value: [0, 0, 0, 0, 0, 0]}}
  plant:  {type: subsystem, diagram: ../../diagrams/plant.yaml}
  master: {type: subsystem, diagram: ../../diagrams/master.yaml}
connections:
  - still.y -> plant.fe
  - plant.q -> master.q, q
  - plant.w -> master.w, w
  - plant.tauI -> master.tauI, tauI
  - plant.fs -> master.fs
  - master.u -> plant.u, u
  - master.tauId -> tauId
