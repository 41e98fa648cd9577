# Estimator and SVF tuning (ROS 2 parameter file). The estimator and svf nodes read it at
# launch; `vss replay --estimator-params config/estimator.yaml` reads the same names offline.
/vsa/estimator:
  ros__parameters:
    alpha_k: 0.0              # update-law gain for Kw; 0 disables (best at 10 bit)
    alpha_d: 0.0
    ul_instrument: true       # regress the update law on q2 rates (no errors-in-variables bias)
    belt_anticipation: true
    torque_noise: 0.002       # [Nm/sqrt(Hz)] the least; raised where the innovations say more
    torque_noise_learn_time: 1.0  # [s] over which it is raised; 0: as given
    kw_noise: 0.5             # [N/m/sqrt(s)]
    dw_noise: 0.05            # [N s/m/sqrt(s)]
    quantisation_aware: true
    schedule_tau: 2.0         # [s]
    q_boost: 100.0
/vsa/svf:
  ros__parameters:
    wn: 94.24777960769379     # [rad/s] = 2 pi 15 Hz
    svf_damping: 0.9
