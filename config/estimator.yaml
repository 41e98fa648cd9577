# Estimator and SVF tuning (ROS 2 parameter file), every setting at its default.
# Written by `python -m vss_ros.settings --write config/estimator.yaml` from the
# declarations in vss_ros/estimator/config.py and vss_ros/svf.py. The estimator and
# svf nodes read it at launch; `vss replay --estimator-params FILE` reads the same
# names offline.
/vsa/estimator:
  ros__parameters:
    belt_anticipation: true  # use Kvsa_eff = Kvsa Kb / (Kvsa + Kb) (the belt in series)
    alpha_k: 0.0  # update-law gain for Kw; 0: the update law off [1/(Nm s^2), 0 .. 1e+07]
    alpha_d: 0.0  # update-law gain for Dw; 0: the update law off [1/Nm, 0 .. 1e+07]
    ul_instrument: true  # instrumental-variable update law: regress on q2 rates, not the noisy r rates
    n_substeps: 8  # output-dynamics sub-steps per sample (Stoermer-Verlet) [-, 1 .. 64]
    torque_noise: 0.002  # unmodelled output torque (process noise), the least [Nm/sqrt(Hz), 0 .. 10]
    q_velocity_noise: 0.002  # drive velocity error (q1: a hundredth of it, m/s) [rad/s/sqrt(Hz), 0 .. 10]
    kvsa_noise: 5.0  # Kvsa random walk [Nm/rad/sqrt(s), 0 .. 10000]
    kw_noise: 0.5  # Kw random walk (how fast Kw may change) [N/m/sqrt(s), 0 .. 100000]
    dw_noise: 0.05  # Dw random walk [N s/m/sqrt(s), 0 .. 10000]
    svf_velocity_noise: 0.0  # std of the SVF r_dot read as a measurement; 0: not read (its delay biases Dw) [rad/s, 0 .. 1000]
    use_kvsa_measurement: true  # correct Kvsa with Kvsa(q1, q2, r) of the encoders
    quantisation_aware: true  # inflate the output-encoder variance by the samples a quantisation error persists
    quantisation_max_inflation: 200.0  # cap of that inflation, in samples at 200 Hz (at a faster rate the same time) [-, 1 .. 10000]
    schedule_tau: 2.0  # decay time of the alpha and Q boosts in contact [s, 0.01 .. 10000]
    alpha_boost: 1.0  # alpha multiplier at first contact [-, 1 .. 10000]
    q_boost: 100.0  # Kw/Dw process-noise multiplier at first contact [-, 1 .. 1e+06]
    backlash_width: 0.0  # extended model: play between motor 2 and the lever [rad, 0 .. 0.5]
    coulomb_friction_torque: 0.0  # extended model: dry friction at the output [Nm, 0 .. 100]
    belt_damping: 0.0  # extended model: damping parallel to the belt [Nms/rad, 0 .. 10000]
    spring_saturation_limit: 0.0  # extended model: the spring bottoms out beyond this deflection; 0: never [rad, 0 .. 1]
    spring_saturation_stop_stiffness: 5000.0  # extended model: bottomed-out spring stiffness [Nm/rad, 0 .. 1e+06]
    hunt_crossley_exponent: 1.0  # extended model: Hunt-Crossley exponent (1: Kelvin-Voigt) [-, 1 .. 2]
    sensor_delay: 0.0  # extended model: output encoder lag (offline alignment only; the node needs 0) [s, 0 .. 1]
    kw0: 0.0  # initial Kw (no prior knowledge: 0) [N/m, 0 .. 1e+06]
    dw0: 0.0  # initial Dw [N s/m, 0 .. 100000]
    kw0_std: 3000.0  # initial Kw standard deviation (tiny: Kw given) [N/m, 1e-09 .. 1e+07]
    dw0_std: 50.0  # initial Dw standard deviation (tiny: Dw given) [N s/m, 1e-09 .. 1e+06]
    wall_rest_std: 0.0  # width of the rig file's wall_rest as a prior: > 0 estimates where the wall is (found in the data at each contact); 0: the rig file's place, tested on the data: learnt within its rig.wall_rest_std once they reject it [m, 0 .. 0.1]
    wall_rest_noise: 0.001  # random walk of the wall place just after a contact (decays over 1 s in contact) [m/sqrt(s), 0 .. 0.1]
    contact_threshold: 6.0  # contact (or a gone wall back) when the wall torque exceeds this many free-motion RMS on top of the frozen quantisation error of a lever at rest [-, 1 .. 1000]
    contact_torque_min: 0.05  # ... and this torque [Nm, 0 .. 100]
    relearn_after: 0.5  # out of contact this long: the contact detector watches for a wall nearer than the known one; in contact with no wall seen this long: the wall is gone [s, 0 .. 10000]
    unilateral_wall: true  # the wall force is clipped at zero (a string only pulls)
    change_threshold: 4.0  # the wall torque residual within this many of its RMS is its noise (the absence test) ... [-, 1 .. 1000]
    change_floor: 0.003  # ... an RMS of at least this share of the wall torque [-, 0 .. 1]
    change_warmup: 2.0  # in contact after a (re)start before the RMS is learnt [s, 0 .. 1000]
    change_rate: 0.01  # wall change: prior rate of a jump in Kw, Dw in contact (the change bank weighs the data against it); 0: never [1/s, 0 .. 1000]
    torque_noise_learn_time: 1.0  # torque_noise raised over this time where the output innovations say it is more (never lowered below it); 0: torque_noise as given [s, 0 .. 10000]
    disruption_gap: 0.1  # a gap in the samples longer than this is a disruption (a watchdog trip, a re-home): the kinematic states and the SVF restart from the sample after it, the wall is kept [s, 0.01 .. 10000]
/vsa/svf:
  ros__parameters:
    wn: 94.24777960769379  # SVF bandwidth Wn [rad/s, 1 .. 10000]
    svf_damping: 0.9  # SVF damping ratio a [-, 0.05 .. 5]
