# The real-time Master of the zero-gravity emulation (seed ch. 4, Figs. 4.4-4.5), run at 1 kHz.
#
#   q, w, tauI, fs (the robot's measurements)
#     -> kinematics: prototype attitude R, centre-of-mass Jacobian J (Titan II, assumed DH table
#        of the block library), at the link angles q - compliance tauI (= q for rigid joints)
#     -> gravity compensation (1.4): fe_est = gp + A^T (fs - f0), the sensed external wrench
#     -> the applied wrench (1.2): fe = fe_est + Mp v_p' + Cp v_p, the prototype's inertial
#        reaction from its measured twist v_p = J w_f (PrototypeReaction; mode_measured_reaction)
#     -> push detection (PushDetector): per component of fe, is something pushing? While not,
#        the JR3 is re-zeroed and the component is taken as zero
#     -> trajectory generator: the spacecraft (1.1) on the pushed components of fe, free on the
#        others, Ms v' + Cs v = S fe, integrated to v (mode_measured_reaction 0: the seed's (1.3)
#        on fe_est, (Ms - S Mp) v' + (Cs - S Cp) v = S fe_est)
#     -> workspace guard: before a joint limit or a singularity, the twist is ramped to zero
#        within bounded decelerations and held (guard_mode, guard_reason, guard_event_step)
#     -> pose feedback: v + K (emulated pose - measured pose)
#     -> damped inverse: qd = J^-1 v, qd' = J^-1 v' (bounded near singularities); a joint at
#        its limit is not driven further
#     -> six joint controllers (1.8)-(1.9), one subsystem array: rate observer (Kalman, resolver
#        + rate sensor), robust adaptation (sigma-modification, dead zones, freezing, boxes),
#        feed-forward of the manipulator's gravity model (seed ch. 3), direct compensation of the
#        push (left open by the seed): J^T fe, fe ~ Ms (Ms - Mp)^-1 fe_est, times compensation_gain
#     -> u, the six valve commands
#
# Additions to the seed's design, each switchable: the measured reaction (mode_measured_reaction),
# push detection and re-zeroing (mode_push_detection), the workspace guard (guard_enable), pose feedback (pose_gain_* 0: off),
# the push compensation (mode_compensation), a Coulomb friction model fed forward on the desired
# rate (joints.<name>.Fc_ff, 0 for none), the rate observer (joints.<name>.rate_source 0: the
# seed's filter alone), the robust adaptation (joints.<name>.sigma_*, dead_zone_*, excitation_*,
# 0: the seed's laws) and the joints' compliance (joint_compliance, 0 for rigid joints).
#
# Operation modes are the Console's switches (tunable parameters mode_*); per-joint gains are the
# Console's joint blocks (joints.<name>.<parameter>). Joint order everywhere: Azimuth, Shoulder,
# Elbow, Pitch, Yaw, Wrist. Frames (zerog_fmu.blocks.domain.rigidbody): world = robot base, z up; twists
# [v; w] and wrenches [f; n] of the prototype's centre of mass in world coordinates.
diagram: master
description: "zero-gravity emulation Master: kinematics, gravity compensation (1.4), trajectory generator (1.3), adaptive joint control (1.8)-(1.9)"
step: 1 ms

parameters:
  # --- operation modes (Console switches) ---
  mode_valves:       {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: valves commanded; 0: every valve closed (hold), estimates frozen"}
  mode_emulation:    {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: the sensed wrench drives the trajectory generator; 0: it is ignored and v keeps its value"}
  mode_adaptation:   {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: adaptation on; 0: every estimate frozen"}
  mode_compensation: {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: direct compensation of the estimated push J^T fe in (1.8) (left open by the seed)"}
  compensation_gain: {value: 0.5, min: 0, max: 1, tunable: true, unit: "1", description: "share of the estimated push compensated directly (1 cancels the prototype's inertia too, which destabilises the light joints)"}
  mode_gravity_model: {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: the manipulator gravity model feeds forward (seed ch. 3); 0: g^ adapts it all"}

  # --- the prototype, as identified (seed 1.4; `zerog identify`) ---
  prototype_mass:  {value: 9.0, min: 0.1, max: 100, unit: kg, description: "prototype mass m (set before a run: the inertias follow it)"}
  prototype_com:   {value: [0.0, 0.0, 0.25], unit: m, description: "prototype centre of mass c, sensor coordinates"}
  sensor_offsets:  {value: [1.5, -2.0, 3.0, 0.10, -0.05, 0.08], unit: "N, N m", tunable: true, description: "JR3 offsets f0 [f; n]"}

  # --- the emulated spacecraft and the prototype's shape: octagonal cylinders of the same size ---
  body_radius:     {value: 0.2, min: 0.01, unit: m, description: "octagon circumradius (0.4 m across corners), both bodies (assumed)"}
  body_length:     {value: 0.5, min: 0.01, unit: m, description: "cylinder length along the sensor z axis, both bodies (assumed)"}
  satellite_mass:  {value: 150.0, min: 1, unit: kg, description: "mass of the emulated satellite Ms (seed 2.1: 150 kg; set before a run: the inertias follow it)"}
  # Uniform solid regular octagonal prism: Izz = m R^2 (1 + 2 cos^2(pi/8)) / 6, Ixx = Iyy = Izz / 2 + m L^2 / 12;
  # same dimensions, so the inertia scales with the mass.
  unit_Izz: body_radius**2*(1 + 2*cos(pi/8)**2)/6
  unit_Ixx: unit_Izz/2 + body_length**2/12
  satellite_inertia: diag([satellite_mass*unit_Ixx, satellite_mass*unit_Ixx, satellite_mass*unit_Izz])
  prototype_inertia: diag([prototype_mass*unit_Ixx, prototype_mass*unit_Ixx, prototype_mass*unit_Izz])

  # --- kinematics ---
  joint_compliance: {value: [0, 0, 0, 0, 0, 0], min: 0, unit: rad/(N m), tunable: true, description: "1 / joint stiffness: the kinematics uses q - compliance tauI, the link angles of flexible joints whose resolvers sit on the actuator side (0: rigid)"}
  mode_link_feedback: {value: [0, 0, 0, 0, 0, 0], min: 0, max: 1, tunable: true, unit: "1", description: "per joint, 1: the velocity loop tracks the link rate of the link observer (flexible joints); 0: the actuator-side rate (rigid joints)"}
  link_stiffness:   {value: [1e5, 1e5, 5e4, 1e4, 1e4, 2e3], min: 1e-9, unit: N m/rad, description: "joint stiffness in the link observer's model (assumed, as the simulated plant's)"}
  link_damping:     {value: [200, 200, 100, 20, 20, 4], min: 0, unit: N m s/rad, description: "joint damping in the link observer's model"}
  link_inertia:     {value: [16, 16, 8, 0.5, 0.3, 0.02], min: 1e-9, unit: kg m^2, description: "the links' own inertia in the link observer's model (the payload acts through the sensed wrench)"}

  # --- the prototype's inertial reaction from its measured motion (PrototypeReaction) ---
  mode_measured_reaction: {value: 1, min: 0, max: 1, unit: "1", description: "1: fe_est + the prototype's inertial reaction, estimated from the measured joint rates, is the applied wrench; the generator runs (1.1) on it and the push detector sees no jolt of the prototype's own. 0: the seed's (1.3), the reaction taken as Mp v' (set before a run: rebuilds)"}
  reaction_corner: {value: 2*pi*20, min: 1e-6, unit: rad/s, description: "corner of the low-pass of the measured twist J w_f whose difference quotient gives the prototype's acceleration"}

  # --- push detection and re-zeroing of the JR3 (PushDetector) ---
  mode_push_detection: {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: the generator integrates only detected pushes, and the JR3 offsets are re-zeroed while nothing pushes; 0: the seed's (1.3) on the raw sensed wrench"}
  push_threshold: {value: [3, 3, 3, 0.2, 0.2, 0.2], min: 0, unit: "N, N m", tunable: true, description: "smallest push detected per component of fe_est (world, centre of mass): above the JR3 noise and the prototype's vibration after the 50 ms low-pass (at most 2.5 N and 0.12 N m measured at rest)"}
  push_confirm:   {value: 0, min: 0, unit: s, tunable: true, description: "a component counts as pushed once above its threshold this long (30 ms rejects the prototype's own jolts, when a joint reverses, but delays every push: measured worse, 11.6 % against 9.0 % linear emulation error over 60 s)"}
  push_release:   {value: 0.02, min: 0, unit: s, tunable: true, description: "the impulse of a push before its detection is handed over to the generator with this time constant (0: in one step, a velocity step that jolts the prototype)"}
  push_hold:      {value: 2, min: 0, unit: s, tunable: true, description: "a push has ended when its filtered component (push_tail_time), below the threshold, changes sign, or at the latest this long after it fell below"}
  push_tail_time: {value: [0.05, 0.05, 0.05, 0.05, 0.05, 0.05], min: 1e-6, unit: s, tunable: true, description: "time constant of the low-pass whose change of sign ends a push's tail below the threshold (0.05: the detector's own)"}
  rezero_time:    {value: 5, min: 0.001, unit: s, tunable: true, description: "time constant of the re-zeroing of the sensed wrench"}

  # --- workspace guard (WorkspaceGuard) and pose feedback (PoseFeedback) ---
  guard_enable:   {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: leave emulation before a joint limit or a singularity"}
  guard_rest:     {value: 1, min: 0, max: 1, tunable: true, unit: "1", description: "1: while the workspace guard holds, every joint is at rest (no Coulomb compensation, m^, c^, Fc^ frozen); 0: the laws go on"}
  guard_release:  {value: 0, min: 0, max: 1, tunable: true, unit: "1", description: "1: leave the guard's hold and emulate again"}
  guard_linear_deceleration:  {value: 0.2, min: 1e-6, unit: m/s^2, tunable: true, description: "largest deceleration of the prototype's centre of mass when the guard stops it"}
  guard_angular_deceleration: {value: 0.5, min: 1e-6, unit: rad/s^2, tunable: true, description: "largest angular deceleration of the prototype when the guard stops it"}
  guard_joint_deceleration: {value: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5], min: 1e-6, unit: rad/s^2, tunable: true, description: "largest deceleration of each joint when the guard stops"}
  guard_manipulability: {value: 0.05, min: 0, tunable: true, unit: "m^3/rad^3", description: "|det J| below which the guard stops (home pose: 0.54)"}
  pose_gain_linear:  {value: 1, min: 0, unit: 1/s, tunable: true, description: "gain of the position feedback (0: open-loop rates)"}
  pose_gain_angular: {value: 1, min: 0, unit: 1/s, tunable: true, description: "gain of the attitude feedback (0: open-loop rates)"}

  # --- damped inverse qd = J^-1 v ---
  damping_max:     {value: 0.05, min: 0, tunable: true, description: damping lambda at a singularity}
  damping_threshold: {value: 0.12, min: 1e-9, tunable: true, unit: "m^3/rad^3", description: "manipulability |det J| below which damping grows"}
  joint_speed_limit: {value: "[deg(64), deg(64), deg(64), deg(90), deg(90), deg(360)]", unit: rad/s, tunable: true, description: "qd is scaled down (direction kept) so that no joint exceeds its limit"}

inputs:
  q:    {width: 6, unit: rad, description: "joint angles (resolvers), Azimuth .. Wrist"}
  w:    {width: 6, unit: rad/s, description: joint rates (rate sensors)}
  tauI: {width: 6, unit: N m, description: actuator torques (from the chamber pressures)}
  fs:   {width: 6, unit: "N, N m", description: "JR3 wrench [f; n] of the prototype on the sensor, sensor coordinates"}

outputs:
  u:      {width: 6, unit: "1", description: valve commands}
  v:      {width: 6, unit: "m/s, rad/s", description: "desired twist of the prototype's centre of mass (trajectory generator), world"}
  qd:     {width: 6, unit: rad/s, description: "desired joint rates J^-1 v"}
  tauId:  {width: 6, unit: N m, description: desired actuator torques (1.8)}
  w_f:    {width: 6, unit: rad/s, description: filtered joint rates used by the controllers}
  fe_est: {width: 6, unit: "N, N m", description: "sensed external wrench gp + A^T (fs - f0) at the centre of mass, world"}
  K1:     {width: 6, unit: N m s/rad, description: scheduled velocity-loop gains}
  velocity_estimates: {width: 24, unit: "kg m^2, N m s/rad, N m, N m, kg m^2, N m s/rad, N m, N m, kg m^2, N m s/rad, N m, N m, kg m^2, N m s/rad, N m, N m, kg m^2, N m s/rad, N m, N m, kg m^2, N m s/rad, N m, N m", description: "per joint [m^, c^, Fc^, g^], Azimuth first"}
  torque_estimates:   {width: 18, unit: "N m/s, N m/rad, 1/s, N m/s, N m/rad, 1/s, N m/s, N m/rad, 1/s, N m/s, N m/rad, 1/s, N m/s, N m/rad, 1/s, N m/s, N m/rad, 1/s", description: "per joint [Q^, P^, L^], Azimuth first"}
  manipulability:     {width: 1, unit: "m^3/rad^3", description: "|det J|: small near a singularity"}
  damping:            {width: 1, description: damping lambda of the inverse in use}
  p_com:              {width: 3, unit: m, description: "measured position of the prototype's centre of mass, world"}
  p_emulated:         {width: 3, unit: m, description: "position of the emulated spacecraft (the generator's integral of v), world"}
  fs_static:          {width: 6, unit: "N, N m", description: "JR3 reading expected at rest in this pose, f0 - A^-T gp (seed Figs. 1.2-1.3)"}
  at_limit:           {width: 6, unit: "1", description: "+1 / -1 where a joint is at its upper / lower limit"}
  a_hat:              {width: 6, unit: rad/s^2, description: "joint accelerations estimated by the rate observers"}
  rate_rejected:      {width: 6, unit: "1", description: "1 where a rate observer's gate rejected this step's rate reading (the Elbow's jumps)"}
  pushed:             {width: 6, unit: "1", description: "1 where the push detector sees a push on the component of fe_est (world [f; n])"}
  wrench_bias:        {width: 6, unit: "N, N m", description: "estimate of the remaining bias of fe_est (re-zeroing), world, centre of mass"}
  quiet_time:         {width: 1, unit: s, description: "seconds since the last detected push"}
  guard_mode:         {width: 1, unit: "1", description: "workspace guard: 0 emulating, 1 stopping, 2 holding"}
  guard_reason:       {width: 1, unit: "1", description: "why the guard stopped: 0 none, 10 + joint (1-6) towards its upper limit, 20 + joint towards its lower limit, 30 singularity (manipulability)"}
  guard_event_step:   {width: 1, unit: "1", description: "the step at which the guard triggered, -1 before"}
  pose_error:         {width: 6, unit: "m, rad", description: "emulated pose minus measured pose of the prototype [position; rotation vector], world"}

blocks:
  # --- kinematics and the sensed wrench (Fig. 4.4) ---
  link_angles:
    type: Expression
    description: "q - compliance tauI: the links' angles behind flexible joints (the joints' deflection under load)"
    params: {formula: "q - c*tauI", inputs: "q, tauI, c", input_widths: 6, width: 6}
  compliance: {type: Constant, params: {value: joint_compliance}}
  link_observer:
    type: LinkObserver
    description: "the links' angles and rates of flexible joints from the actuator side and the sensed wrench"
    params: {k: link_stiffness, d: link_damping, m_link: link_inertia}
  net_torque:
    type: Expression
    description: "J^T fe_est - tau_g: the sensed wrench's and the gravity model's torques, which drive the links"
    params: {formula: "ts - tg", inputs: "ts, tg", input_widths: 6, width: 6}
  unused_link_angles: {type: Terminator, params: {width: 6}}
  link_feedback: {type: Constant, params: {value: mode_link_feedback}}
  kinematics:
    type: TitanKinematics
    description: Titan II forward kinematics and centre-of-mass Jacobian (assumed DH table, block default)
    params: {c: prototype_com}
  gravity_compensation:
    type: PrototypeGravity
    description: "(1.4): removes the prototype's weight and the JR3 offsets from fs"
    params: {m: prototype_mass, c: prototype_com, f0: sensor_offsets}
  emulation_switch:
    type: Gain
    description: "Console switch: the sensed wrench reaches the trajectory generator only in emulation mode"
    params: {K: mode_emulation, width: 6}
  reaction:
    type: PrototypeReaction
    description: "the prototype's inertial wrench Mp v_p' + Cp v_p from its measured twist J w_f"
    params: {m: prototype_mass, I: prototype_inertia, a: reaction_corner}
  applied_wrench:
    type: Expression
    description: "fe_est + the measured reaction: the wrench applied to the prototype (mode_measured_reaction 1), or fe_est (0)"
    params: {formula: "fe + k*r", inputs: "fe, r", input_widths: 6, width: 6, names: "k", values: [mode_measured_reaction]}
  unused_twist: {type: Terminator, params: {width: 6}}
  sensed_push:
    type: Expression
    description: "the detected push without the measured reaction (S (fe_est - b)): its compensation on the joints must not cancel the prototype's inertia"
    params: {formula: "push - k*pushed*r", inputs: "push, pushed, r", input_widths: 6, width: 6, names: "k", values: [mode_measured_reaction]}
  push_detector:
    type: PushDetector
    description: "is the prototype pushed? per component; re-zeroes the sensed wrench while it is not"
    params: {threshold: push_threshold, tau_tail: push_tail_time, confirm: push_confirm, tau_release: push_release, hold: push_hold, tau_bias: rezero_time, enable: mode_push_detection}
  trajectory:
    type: TrajectoryGenerator
    description: "(1.3) on the pushed components, the free spacecraft (1.1) on the others; the prototype's measured attitude for the inertia matrices"
    params:
      ms: satellite_mass
      Is: satellite_inertia
      mp: prototype_mass*(1 - mode_measured_reaction)
      Ip: prototype_inertia*(1 - mode_measured_reaction)
      measured_attitude: 1
      gated: 1
  predicted_rates:
    type: DampedInverse
    description: "J^-1 v of the emulated twist, for the workspace guard's prediction"
    params: {lambda_max: damping_max, w_threshold: damping_threshold, qd_max: joint_speed_limit}
  workspace_guard:
    type: WorkspaceGuard
    description: "stops the prototype within bounded deceleration before a joint limit or a singularity, and holds it"
    params:
      a_linear: guard_linear_deceleration
      a_angular: guard_angular_deceleration
      a_joint: guard_joint_deceleration
      manipulability_min: guard_manipulability
      enable: guard_enable
      release: guard_release
  pose_feedback:
    type: PoseFeedback
    description: "the prototype follows the emulated pose, not only its twist"
    params: {k_linear: pose_gain_linear, k_angular: pose_gain_angular}
  inverse:
    type: DampedInverse
    description: "qd = J^-1 v (Problem 1), damped near singularities, scaled to the speed limits"
    params: {lambda_max: damping_max, w_threshold: damping_threshold, qd_max: joint_speed_limit}
  acceleration_inverse:
    type: DampedInverse
    description: "qd' = J^-1 v' (the J' qd term is negligible at these speeds)"
    params: {lambda_max: damping_max, w_threshold: damping_threshold, qd_max: [1e3, 1e3, 1e3, 1e3, 1e3, 1e3]}
  limit_guard:
    type: Expression
    description: "safety: a joint at a limit is not driven further into it (its qd is zeroed)"
    params: {formula: "qd*(1 - (limit*qd > 0))", inputs: "qd, limit", input_widths: 6, width: 6}
  push_estimate:
    type: Gain
    description: "the external push fe ~ Ms (Ms - Mp)^-1 fe_est (exact for bodies of one shape, whose inertias scale with the mass)"
    params: {K: compensation_gain*satellite_mass/(satellite_mass - prototype_mass), width: 6}
  wrench_torques:
    type: JointTorqueFromWrench
    description: "J^T fe: the push's torque on each joint, for its direct compensation"
  sensed_torques:
    type: JointTorqueFromWrench
    description: "J^T fe_est: the sensed wrench's torque on each joint, for the rate observers' joint model"
  gravity_model:
    type: ManipulatorGravity
    description: "the manipulator's gravity model (seed ch. 3), plus the prototype's weight unless the sensed wrench is compensated directly"
    params: {c: prototype_com, payload_mass: prototype_mass}
  gravity_switch:
    type: Gain
    params: {K: mode_gravity_model, width: 6}

  unused_fs_com:    {type: Terminator, params: {width: 6}}
  unused_attitude:  {type: Terminator, description: "the generator's own attitude (the measured one is used)", params: {width: 9}}
  unused_p_sensor:  {type: Terminator, params: {width: 3}}
  unused_scalars:   {type: Terminator, description: "the inverses' other monitoring signals", params: {width: 5}}

  # --- Console switches as signals ---
  valves:       {type: Constant, params: {value: mode_valves*ones(6)}}
  adaptation:   {type: Constant, params: {value: mode_adaptation*ones(6)}}
  compensation: {type: Constant, params: {value: mode_compensation*ones(6)}}
  held:
    type: Expression
    description: "every joint at rest while the workspace guard holds: no Coulomb compensation, its law frozen (on the rate noise alone Fc^ can only fall, into a negative compensation that chatters)"
    params: {formula: "k*(mode > 1.5)*ones(6)", inputs: "mode", input_widths: 1, width: 6, names: "k", values: [guard_rest]}

  # --- the six joint controllers (Fig. 4.5), one value per joint ---
  # Tuning rule (imperfections on): with m the joint's effective inertia at the home pose (links and
  # prototype: 47, 41.6, 23.6, 6.0, 3.4, 0.18 kg m^2), K1 = 80 m at speed (a velocity-loop bandwidth
  # of 80 rad/s); at rest, where the Coulomb friction holds the joint, half of that, a quarter on the Azimuth (below) (the seed
  # raised K1 at low speed against friction; here the friction model Fc_ff breaks the joint away,
  # and a lower gain at rest keeps the rate sensor's noise out of the valves: the largest number of
  # valve sign changes in a second fell from 47 to 5, measured). The gravity and Coulomb adaptations
  # act as an integral action of gain lg + lF when the joint moves, so lg = lF = K1^2 / (3.92 m)
  # gives a damping ratio of about 0.7 (the seed's "high adaptation gains" without its
  # oscillations); lm = lc = lg / 10. The torque loop runs at K2 = 400 1/s (the Yaw's below), the rate filter's
  # low-pass at 25 Hz behind the Kalman observer. Initial estimates are 80 % of the plant's values;
  # the friction model Fc_ff is 80 % of the plant's Coulomb friction. Robust adaptation: boxes of a
  # factor 2 around the initial estimates; dead zones at about 3 deviations of the noise on the
  # velocity error (m^, c^, Fc^; none on g^, the integral action) and on the torque error;
  # sigma-modification of 0.01-0.02 1/s; Q^ adapts only while |u| > 0.1, P^ while |w| > 0.05 rad/s,
  # m^ while |wd'| > 0.05 rad/s^2, c^ while |wd| > 0.01 rad/s. Below a desired rate of 0.002 rad/s
  # (rest_rate, a tenth of a degree a second; and while the workspace guard holds) a joint is at
  # rest: no Coulomb compensation on its noisy rate, m^, c^, Fc^ frozen (measured: the worst valve's
  # reversals over the impulsive run's first minute 5.1 -> 1.45 1/s, over 300 s 1.05 -> 0.85; a
  # 1000 kg satellite under three times the push, 120 s: 68 -> 4.0). The rate observers (kinematic
  # Kalman filters, observer_model 0) use an acceleration random-walk density sigma_d of 60
  # rad/s^2/sqrt(s), 8 on the Azimuth: a slower estimate keeps the rate noise out of the valve of
  # the heaviest joint, which creeps at rest (300 s, measured: Azimuth valve reversals 32 -> 0.5
  # 1/s in the smooth run, 7.3 -> 1.3 in the impulsive one; 20 on every joint made the emulation
  # error 16 %, 30 on the Yaw the smooth run's 15 %). The Yaw's torque loop runs at K2 = 200 1/s:
  # the light joint creeps through its friction after the pushes, and at 400 its valve reversed
  # 3.9 times a second over 300 s (impulsive; 1.0 at 200, the angular emulation error over the
  # pushes 6.9 -> 7.6 %). The Azimuth's K1 at rest is 20 m, not 40 m: over eight noise seeds
  # (diagrams/campaigns/noise_seeds.yaml, 300 s) its valve reversed up to 2.8 times a second
  # after the pushes in the impulsive run (0.72-2.81 over the seeds; seed 1, the shipped one,
  # 0.83), its noise crossing the metric's +-0.02 band; at 20 m 0.23-0.30, and 0.22-0.45 in the
  # smooth run, the other figures within the seeds' spread (60 s, 1000 kg: 2.6 -> 0.18).
  joints:
    type: subsystem
    diagram: subsystems/joint_controller.yaml
    count: 6
    names: [azimuth, shoulder, elbow, pitch, yaw, wrist]
    params:
      K1_min:  [3760, 3328, 1888, 480, 272, 14.4]
      K1_max:  [940, 1664, 944, 240, 136, 7.2]
      w_K1:    [0.05, 0.05, 0.05, 0.05, 0.05, 0.05]
      b:       [200, 200, 200, 200, 200, 200]
      rest_rate: [0.002, 0.002, 0.002, 0.002, 0.002, 0.002]
      lm:      [7673, 6792, 3853, 980, 555, 29.4]
      lc:      [7673, 6792, 3853, 980, 555, 29.4]
      lF:      [76730, 67920, 38530, 9796, 5551, 294]
      lg:      [76730, 67920, 38530, 9796, 5551, 294]
      m0:      [37.6, 33.3, 18.9, 4.8, 2.72, 0.144]
      c0:      [160, 160, 120, 16, 16, 8]
      Fc0:     [0, 0, 0, 0, 0, 0]
      Fc_ff:   [120, 232, 120, 52, 32, 2.4]
      tauId0:  [0, 408.7, 219.3, 93.1, 0, 0]
      rate_limit:  [20, 20, 20, 20, 20, 20]
      rate_corner: [157, 157, 157, 157, 157, 157]
      K2:      [400, 400, 400, 400, 200, 400]
      lQ:      [6400, 6400, 5000, 1720, 1720, 1000]
      lP:      [3860, 3860, 3000, 740, 740, 110]
      Q0:      [65600, 65600, 51200, 17600, 17600, 10400]
      P0:      [58700, 58700, 45800, 11200, 11200, 1660]
      L0:      [16, 16, 19, 29, 29, 48]
      m_link:  [16, 16, 8, 0.5, 0.3, 0.02]
      observer_model: 0
      sigma_d: [8, 60, 60, 60, 60, 60]
      Fc_max:  [60, 120, 60, 26, 16, 1.2]
      g_max:   [200, 400, 300, 100, 80, 15]
      sigma_velocity:      [0.01, 0.01, 0.01, 0]
      dead_zone_velocity:  [0.003, 0.003, 0.003, 0]
      excitation_velocity: [0.05, 0.01, 0.9, 0]
      sigma_torque:        [0.1, 0.1, 0.1]
      dead_zone_torque:    [[13, 13, 13], [11, 11, 11], [7, 7, 7], [2, 2, 2], [1.6, 1.6, 1.6], [0.06, 0.06, 0.06]]
      excitation_torque:   [0.1, 0.05, 0]

connections:
  - q -> link_angles.q
  - tauI -> link_angles.tauI, joints.tauI
  - compliance.y -> link_angles.c
  - link_angles.y -> kinematics.q, gravity_model.q
  - fs -> gravity_compensation.fs
  - kinematics.R -> gravity_compensation.R, trajectory.R, pose_feedback.R, reaction.R
  - kinematics.J -> inverse.J, acceleration_inverse.J, wrench_torques.J, sensed_torques.J, predicted_rates.J, reaction.J
  - gravity_compensation.fe_est -> applied_wrench.fe, sensed_torques.w, fe_est
  - reaction.reaction -> applied_wrench.r, sensed_push.r
  - reaction.twist -> unused_twist.u
  - applied_wrench.y -> push_detector.fe_est
  - push_detector.wrench -> emulation_switch.u
  - push_detector.push -> sensed_push.push
  - sensed_push.y -> push_estimate.u
  - push_detector.pushed -> trajectory.pushed, sensed_push.pushed, pushed
  - push_detector.bias -> wrench_bias
  - push_detector.quiet_time -> quiet_time
  - emulation_switch.y -> trajectory.wrench
  - gravity_compensation.fs_com -> unused_fs_com.u
  - push_estimate.y -> wrench_torques.w
  - trajectory.v -> predicted_rates.v, workspace_guard.v, v
  - trajectory.v_dot -> workspace_guard.v_dot
  - predicted_rates.qd -> workspace_guard.qd
  - link_angles.y -> workspace_guard.q
  - kinematics.manipulability -> workspace_guard.manipulability
  - workspace_guard.v_out -> pose_feedback.v
  - workspace_guard.v_dot_out -> acceleration_inverse.v
  - workspace_guard.mode -> guard_mode, pose_feedback.hold, held.mode
  - held.y -> joints.rest
  - workspace_guard.reason -> guard_reason
  - workspace_guard.event_step -> guard_event_step
  - kinematics.p_com -> pose_feedback.p
  - pose_feedback.v_out -> inverse.v
  - pose_feedback.error -> pose_error
  - predicted_rates.damping -> unused_scalars.u[4]
  - predicted_rates.manipulability -> unused_scalars.u[5]
  - inverse.qd -> limit_guard.qd
  - limit_guard.y -> joints.wd, qd, workspace_guard.qd_cmd
  - acceleration_inverse.qd -> joints.wd_dot
  - w -> joints.w
  - q -> joints.q
  - sensed_torques.tau -> joints.tau_sensed, net_torque.ts
  - gravity_model.tau_g -> net_torque.tg
  - net_torque.y -> link_observer.tau_net
  - q -> link_observer.q
  - w -> link_observer.w
  - tauI -> link_observer.tauI
  - link_observer.w_link -> joints.w_link
  - link_observer.q_link -> unused_link_angles.u
  - link_feedback.y -> joints.link_feedback
  - joints.a_hat -> a_hat
  - joints.rate_rejected -> rate_rejected
  - wrench_torques.tau -> joints.tau_ext
  - gravity_model.tau_g -> gravity_switch.u
  - gravity_switch.y -> joints.tau_g
  - valves.y -> joints.valves
  - adaptation.y -> joints.adapt
  - compensation.y -> joints.compensate
  - joints.u -> u
  - joints.tauId -> tauId
  - joints.w_f -> w_f, reaction.w
  - joints.K1 -> K1
  - joints.velocity_estimates -> velocity_estimates
  - joints.torque_estimates -> torque_estimates
  - kinematics.manipulability -> manipulability
  - kinematics.limit -> limit_guard.limit, at_limit
  - kinematics.p_com -> p_com
  - kinematics.p_sensor -> unused_p_sensor.u
  - inverse.damping -> damping
  - inverse.manipulability -> unused_scalars.u[1]
  - acceleration_inverse.damping -> unused_scalars.u[2]
  - acceleration_inverse.manipulability -> unused_scalars.u[3]
  - trajectory.p -> p_emulated
  - trajectory.R -> unused_attitude.u
  - gravity_compensation.fs_static -> fs_static
