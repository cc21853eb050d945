# The console tests' stand-in for a Master with its plant in one FMU: two servo axes
# (servo_axis.yaml) as a subsystem array, so that parameters are named like the Master's joint
# panels (axes.one.Kp, as joints.elbow.K2). Tunable: axes.*.Kp, ref, enable; fixed: axes.*.tau.
diagram: servo
description: two-axis servo
step: 1 ms
parameters:
  ref:    {value: [1.0, -0.5], min: -2, max: 2, unit: rad, tunable: true, description: position reference}
  enable: {value: 1, min: 0, max: 1, tunable: true, description: "1: control on, 0: actuator command zero"}
outputs: {y: 2, u: 2}
blocks:
  r:    {type: Constant, params: {value: ref}}
  en:   {type: Constant, params: {value: "[enable, enable]"}}
  axes: {type: subsystem, diagram: servo_axis.yaml, count: 2, names: [one, two], params: {Kp: [2.0, 3.0]}}
connections:
  - r.y -> axes.ref
  - en.y -> axes.enable
  - axes.y -> y
  - axes.u -> u
