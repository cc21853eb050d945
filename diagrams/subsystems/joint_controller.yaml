# One joint of the Master: the seed's joint velocity controller (Fig. 4.5), an adaptive backstepping
# design in two steps, (1.8) then (1.9):
#
#   resolver q, rate w --[Kalman observer]--[rate limiter + low-pass]--> w_f   (the Elbow's rate jumps, ch. 3;
#                        the observer is switchable: rate_source 0 feeds w to the seed's filter alone)
#   step 1 (1.8):  tauId = m^ wd' + c^ wd + g^ + tau_ff + Fc^ tanh(b w_f) - s tau_ext - K1 (w_f - wd)
#   feed-forward:  tau_ff = tau_g + Fc_ff tanh(b wd)   (the gravity model, and a friction model on
#                  the desired rate: it breaks away as soon as the motion is asked for; not in the
#                  seed, Fc_ff: 0 gives the seed's controller, where Fc^ alone compensates friction)
#   derivative:    tauId' ~ a s / (s + a) tauId,   2 pi < a < 4 pi
#   step 2 (1.9):  u = Q^-1 (P^ w_f + L^ tauI - K2 (tauI - tauId) + tauId'),   |u| <= u_max
#
# with the adaptation laws of the seed (estimates m^, c^, Fc^, g^ and Q^, P^, L^) and K1 scheduled on
# the desired speed: K1 = K1_min + (K1_max - K1_min) exp(-|wd| / w_K1).
# The Master instantiates it six times (Azimuth .. Wrist) with one value per joint for each
# parameter; the Console edits the tunable ones as joints.<name>.<parameter>.
diagram: joint_controller
description: adaptive backstepping velocity and torque control of one hydraulic joint, seed (1.8)-(1.9)
step: 1 ms

parameters:
  enable:   {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: this joint is controlled, 0: its valve is closed and its estimates frozen"}
  # --- velocity loop, step 1 (1.8) ---
  K1_min:   {value: 400, min: 0, unit: N m s/rad, tunable: true, description: velocity-loop gain at high desired speed}
  K1_max:   {value: 800, min: 0, unit: N m s/rad, tunable: true, description: velocity-loop gain at rest (friction dominates)}
  w_K1:     {value: 0.05, min: 1e-6, unit: rad/s, tunable: true, description: desired speed at which K1 has fallen 63 % of the way to K1_min}
  b:        {value: 200, min: 100, max: 400, unit: s/rad, tunable: true, description: "tanh(b w) replaces sgn(w) in the Coulomb term"}
  rest_rate: {value: 0, min: 0, unit: rad/s, tunable: true, description: "a desired rate |wd| below this is rest: no Coulomb compensation, m^, c^, Fc^ frozen (0: only the rest input)"}
  lm:       {value: 500, min: 0, tunable: true, unit: "kg m^2 s^2/rad^2", description: adaptation gain of the inertia estimate m^}
  lc:       {value: 5000, min: 0, tunable: true, unit: "N m s^2/rad^3", description: adaptation gain of the viscous friction estimate c^}
  lF:       {value: 2e4, min: 0, tunable: true, unit: "N m/rad", description: adaptation gain of the Coulomb friction estimate Fc^}
  lg:       {value: 2e4, min: 0, tunable: true, unit: "N m/rad", description: adaptation gain of the residual gravity estimate g^}
  m0:       {value: 20, min: 1e-6, unit: kg m^2, description: initial inertia estimate}
  c0:       {value: 100, min: 1e-6, unit: N m s/rad, description: initial viscous friction estimate}
  Fc0:      {value: 50, unit: N m, description: initial Coulomb friction estimate}
  g0:       {value: 0, unit: N m, description: "initial residual gravity estimate (the gravity model gives the rest)"}
  Fc_ff:    {value: 0, min: 0, unit: N m, tunable: true, description: "Coulomb friction model fed forward on the desired rate (0: none, as in the seed)"}
  # --- robust adaptation (joint_control.py; each can be switched off: sigma 0, dead zone 0,
  # excitation 0, box large): without persistent excitation the seed's gradient laws follow the
  # noise (the valve gains Q^ fell to their floor in long runs); these keep every estimate
  # bounded near its physical value (Ioannou & Sun, Robust Adaptive Control, ch. 8) ---
  box:      {value: 2, min: 1, unit: "1", description: "projection box of m^, c^, Q^, P^, L^: [x0 / box, x0 box] around the initial estimate x0 (the hydraulic and link estimates, ARCHITECTURE.md)"}
  m_min:    m0/box
  m_max:    m0*box
  c_min:    c0/box
  c_max:    c0*box
  Fc_max:   {value: 5000, min: 0, unit: N m, description: "projection bound of |Fc^ - Fc0| (Fc^ is a residual beside the friction model Fc_ff and may be negative)"}
  g_max:    {value: 5000, min: 0, unit: N m, description: "projection bound of |g^ - g0| (the gravity model's residual)"}
  sigma_velocity:      {value: [0, 0, 0, 0], min: 0, unit: 1/s, tunable: true, description: "sigma-modification of [m^, c^, Fc^, g^]: leak rate towards the initial estimates"}
  dead_zone_velocity:  {value: [0, 0, 0, 0], min: 0, unit: rad/s, tunable: true, description: "dead zones on the velocity error w - wd seen by the adaptation of [m^, c^, Fc^, g^] (about 3 deviations of the rate estimate's noise; g^ is the loop's integral action: 0)"}
  excitation_velocity: {value: [0, 0, 0, 0], min: 0, unit: "rad/s^2, rad/s, 1, 1", tunable: true, description: "[|wd'|, |wd|, |tanh(b w)|, 1] below which [m^, c^, Fc^, g^] is frozen"}
  # --- the joint rate the loops use: the seed's rate limiter + low-pass, or the observer ---
  rate_source: {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "what goes into the rate limiter + low-pass (seed ch. 3): 0 the rate sensor's reading, 1 the Kalman observer's estimate (JointRateObserver: resolver and rate sensor fused, the Elbow's jumps gated out)"}
  rate_limit:  {value: 20, min: 0, unit: rad/s^2, tunable: true, description: largest credible change of the joint rate (its acceleration limit)}
  rate_corner: {value: 2*pi*20, min: 0, unit: rad/s, tunable: true, description: corner of the low-pass after the rate limiter}
  sigma_q:     {value: 2*pi/2**16/sqrt(12), min: 1e-12, unit: rad, tunable: true, description: "resolver noise deviation (16 bits: quantisation step / sqrt(12))"}
  sigma_w:     {value: 0.005, min: 1e-12, unit: rad/s, tunable: true, description: "rate sensor noise deviation (seed 1.3)"}
  sigma_d:     {value: 20, min: 0, unit: rad/s^2/sqrt(s), tunable: true, description: "random-walk density of what the joint model misses (the observer's bandwidth: larger is faster and noisier)"}
  gate:        {value: 4, min: 0, tunable: true, unit: "1", description: "rate readings further than gate deviations from the prediction are rejected (the Elbow's jumps); 0: none"}
  observer_model: {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: the observer predicts with the joint model (1.6); 0: a kinematic filter"}
  m_link:      {value: 16, min: 1e-6, unit: kg m^2, tunable: true, description: "the joint's own link inertia in the observer's model (the payload acts through the sensed wrench)"}
  # --- torque loop, step 2 (1.9) ---
  a:        {value: 3*pi, min: 2*pi, max: 4*pi, unit: rad/s, tunable: true, description: corner of the filtered derivative of tauId}
  tauId0:   {value: 0, unit: N m, description: "tauId at the start (the holding torque): the derivative filter starts at rest there"}
  K2:       {value: 150, min: 0, unit: 1/s, tunable: true, description: torque-loop gain}
  lQ:       {value: 5000, min: 0, tunable: true, unit: "1/s^2", description: adaptation gain of the valve gain estimate Q^}
  lP:       {value: 3000, min: 0, tunable: true, unit: "1/rad^2", description: adaptation gain of the velocity coupling estimate P^}
  lL:       {value: 3e-4, min: 0, tunable: true, unit: "1/(N^2 m^2 s^2)", description: adaptation gain of the leakage estimate L^}
  Q0:       {value: 5e4, min: 1e-9, unit: N m/s, description: "initial valve gain estimate (per unit valve command), > 0: Q^-1 in (1.9) exists inside the box"}
  P0:       {value: 5e4, min: 1e-6, unit: N m/rad, description: initial velocity coupling estimate}
  L0:       {value: 20, min: 1e-6, unit: 1/s, description: initial leakage estimate}
  u_max:    {value: 1, min: 0, tunable: true, unit: "1", description: valve command limit}
  Q_min:    Q0/box
  Q_max:    Q0*box
  P_min:    P0/box
  P_max:    P0*box
  L_min:    L0/box
  L_max:    L0*box
  sigma_torque:      {value: [0, 0, 0], min: 0, unit: 1/s, tunable: true, description: "sigma-modification of [Q^, P^, L^]: leak rate towards the initial estimates"}
  dead_zone_torque:  {value: [0, 0, 0], min: 0, unit: N m, tunable: true, description: "dead zones on the torque error tauI - tauId seen by the adaptation of [Q^, P^, L^] (about 3 deviations of its noise)"}
  excitation_torque: {value: [0, 0, 0], min: 0, unit: "1, rad/s, N m", tunable: true, description: "[|u|, |w|, |tauI|] below which [Q^, P^, L^] is frozen"}

inputs:
  wd:       {width: 1, unit: rad/s, description: desired joint rate (qd = J^-1 v)}
  wd_dot:   {width: 1, unit: rad/s^2, description: desired joint acceleration}
  q:        {width: 1, unit: rad, description: measured joint angle (resolver)}
  w:        {width: 1, unit: rad/s, description: measured joint rate}
  tauI:     {width: 1, unit: N m, description: measured actuator torque (chamber pressures)}
  tau_ext:  {width: 1, unit: N m, description: "J_i^T A^T (fs - f0): torque of the sensed payload wrench on this joint"}
  tau_g:    {width: 1, unit: N m, description: gravity-model feed-forward}
  w_link:   {width: 1, unit: rad/s, description: "the link observer's link rate (flexible joints)"}
  link_feedback: {width: 1, unit: "1", description: "switch: 1 the velocity loop tracks w_link, 0 the filtered (actuator-side) rate"}
  tau_sensed: {width: 1, unit: N m, description: "J_i^T fe_est: the sensed wrench (gravity-compensated, payload reaction included) on this joint, for the observer's model"}
  valves:   {width: 1, unit: "1", description: "Console switch: 1 valves commanded, 0 all valves closed"}
  adapt:    {width: 1, unit: "1", description: "Console switch: 1 adaptation on, 0 estimates frozen"}
  compensate: {width: 1, unit: "1", description: "Console switch: 1 direct compensation of the sensed wrench (tau_ext)"}
  rest:     {width: 1, unit: "1", description: "switch: 1 the joint is held at rest (the workspace guard's hold): no Coulomb compensation, m^, c^, Fc^ frozen, g^ goes on"}

outputs:
  u:        {width: 1, unit: "1", description: valve command}
  tauId:    {width: 1, unit: N m, description: desired actuator torque}
  w_f:      {width: 1, unit: rad/s, description: filtered joint rate used by the loops}
  a_hat:    {width: 1, unit: rad/s^2, description: "the observer's joint acceleration"}
  rate_rejected: {width: 1, unit: "1", description: "1 where the observer's gate rejected this step's rate reading"}
  K1:       {width: 1, unit: N m s/rad, description: scheduled velocity-loop gain}
  velocity_estimates: {width: 4, unit: "kg m^2, N m s/rad, N m, N m", description: "[m^, c^, Fc^, g^]"}
  torque_estimates:   {width: 3, unit: "N m/s, N m/rad, 1/s", description: "[Q^, P^, L^]"}

blocks:
  joint_on:
    type: Gain
    description: the joint runs when the Console's valve switch and its own enable are both on
    params: {K: enable}
  rate_filter:
    type: JumpFilter
    params: {rate: rate_limit, a: rate_corner, width: 1}
  observer:
    type: JointRateObserver
    params: {width: 1, sigma_q: sigma_q, sigma_w: sigma_w, sigma_d: sigma_d, gate: gate}
  joint_model:
    type: Expression
    description: "(1.6) solved for the acceleration: (tauI - tau_g + J_i^T fe_est - c^ w - Fc^ tanh(b w) - Fc_ff tanh(b w)) / m_link, times observer_model"
    params:
      formula: "k*(tauI - tau_g + tau_sensed - friction - Fc_ff*tanh(b*w))/m"
      inputs: "tauI, tau_g, tau_sensed, w, friction"
      names: "k, m, Fc_ff, b"
      values: [observer_model, m_link, Fc_ff, b]
  rate_choice:
    type: Switch
    description: "rate_source 0 (in1): the rate sensor's reading; 1 (in2): the observer's estimate, into the seed's filter"
    params: {count: 2, width: 1}
  rate_source_signal: {type: Constant, description: "the switch's mode: in1 the rate sensor, in2 the observer", params: {value: 1 + rate_source}}
  rejected:
    type: Expression
    params: {formula: "1 - a", inputs: a}
  loop_rate:
    type: Switch
    description: "the rate the velocity loop tracks: in1 the filtered joint rate, in2 the link observer's (flexible joints)"
    params: {count: 2, width: 1}
  link_mode:
    type: Expression
    description: "the switch's mode from link_feedback: 1 + link_feedback"
    params: {formula: "1 + s", inputs: s}
  unused_observer: {type: Terminator, description: "the observer's angle and disturbance estimates", params: {width: 2}}
  friction_model:
    type: Expression
    description: "the feed-forward tau_g + Fc_ff tanh(b wd)"
    params: {formula: "tau_g + Fc_ff*tanh(b*wd)", inputs: "tau_g, wd", names: "Fc_ff, b", values: [Fc_ff, b]}
  velocity_loop:
    type: AdaptiveVelocityLoop
    params:
      K1_min: K1_min
      K1_max: K1_max
      w_K1: w_K1
      b: b
      rest_rate: rest_rate
      lm: lm
      lc: lc
      lF: lF
      lg: lg
      theta0: [m0, c0, Fc0, g0]
      theta_min: [m_min, c_min, Fc0 - Fc_max, g0 - g_max]
      theta_max: [m_max, c_max, Fc0 + Fc_max, g0 + g_max]
      sigma: sigma_velocity
      dead_zone: dead_zone_velocity
      excitation: excitation_velocity
  dtauId:
    type: FilteredDerivative
    params: {a: a, initial: tauId0}
  torque_loop:
    type: AdaptiveTorqueLoop
    params:
      K2: K2
      lQ: lQ
      lP: lP
      lL: lL
      u_max: u_max
      theta0: [Q0, P0, L0]
      theta_min: [Q_min, P_min, L_min]
      theta_max: [Q_max, P_max, L_max]
      sigma: sigma_torque
      dead_zone: dead_zone_torque
      excitation: excitation_torque

connections:
  - valves -> joint_on.u
  - joint_on.y -> velocity_loop.enable, torque_loop.enable
  - adapt -> velocity_loop.adapt, torque_loop.adapt
  - compensate -> velocity_loop.compensate
  - rest -> velocity_loop.rest
  - w -> rate_choice.in1, observer.w
  - q -> observer.q
  - observer.w_hat -> rate_choice.in2, joint_model.w
  - rate_source_signal.y -> rate_choice.mode
  - rate_choice.y -> rate_filter.u
  - rate_filter.y -> torque_loop.w, loop_rate.in1
  - w_link -> loop_rate.in2
  - link_feedback -> link_mode.s
  - link_mode.y -> loop_rate.mode
  - loop_rate.y -> velocity_loop.w, w_f
  - tau_sensed -> joint_model.tau_sensed
  - joint_model.y -> observer.a_model
  - observer.a_hat -> a_hat
  - observer.q_hat -> unused_observer.u[1]
  - observer.d_hat -> unused_observer.u[2]
  - observer.accepted -> rejected.a
  - rejected.y -> rate_rejected
  - wd -> velocity_loop.wd, friction_model.wd
  - wd_dot -> velocity_loop.wd_dot
  - tau_ext -> velocity_loop.tau_ext
  - tau_g -> friction_model.tau_g, joint_model.tau_g
  - friction_model.y -> velocity_loop.tau_g
  - velocity_loop.tauId -> dtauId.u, torque_loop.tauId, tauId
  - dtauId.y -> torque_loop.tauId_dot
  - tauI -> torque_loop.tauI, joint_model.tauI
  - torque_loop.u -> u
  - velocity_loop.K1 -> K1
  - velocity_loop.estimates -> velocity_estimates
  - velocity_loop.friction -> joint_model.friction
  - torque_loop.estimates -> torque_estimates
