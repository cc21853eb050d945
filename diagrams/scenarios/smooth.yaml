# Smooth force-moments, like a hand pushing the prototype (seed 2.2, Fig. 2.4).
#
# The plan of the impulsive scenario (every axis pushed, braked, pushed back and braked again, so
# that the emulated spacecraft ends where it began), with longer, gentler pushes: pulses of 1.5 s
# smoothed by two first-order lags (a critically damped second-order filter). A smooth push keeps
# the impulse of its pulse (the filter's gain at zero frequency is 1), so every brake still stops
# its push exactly.
diagram: smooth
description: "smooth force-moment pushes of about 2 s on every axis (seed Fig. 2.4), sized for the Titan II's workspace"
step: 1 ms

parameters:
  force:         {value: [-12, 20, 15], unit: N, tunable: true, description: "push force along world x, y, z (before smoothing)"}
  moment:        {value: [0.7, 1.0, 0.7], unit: N m, tunable: true, description: "push moment about world x, y, z (before smoothing)"}
  push_duration: {value: 0.6, min: 0.001, max: 2, unit: s, tunable: true, description: "duration of each push before smoothing (at most 2 s: the plan's closest push and brake on one axis)"}
  combined:      {value: [8, -10, 6, 0.4, -0.5, 0.4], unit: "N, N m", tunable: true, description: a push on several axes at once}
  smoothing:     {value: 0.3, min: 0.001, unit: s, tunable: true, description: time constant of each of the two lags}

outputs:
  fe: {width: 6, unit: "N, N m", description: "external wrench [f; n] at the prototype's centre of mass, world"}

blocks:
  pushes:
    type: subsystem
    diagram: impulsive.yaml
    description: the impulsive plan, with longer pulses
    params: {force: force, moment: moment, pulse_duration: push_duration, combined: combined}
  lag1:
    type: LowPass
    params: {tau: smoothing, width: 6}
  lag2:
    type: LowPass
    params: {tau: smoothing, width: 6}

connections:
  - pushes.fe -> lag1.u
  - lag1.y -> lag2.u
  - lag2.y -> fe
