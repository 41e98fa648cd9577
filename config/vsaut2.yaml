# vsaUT-II rig file (docs/model.md §1.6, contract). A ROS 2 parameter file: every node and every
# offline tool reads it. Values marked "assumed" are not published for the vsaUT-II;
# replace them with your rig's identified values.
/**:
  ros__parameters:
    rig:
      name: vsaut2
      spring_stiffness: 30000.0    # k [N/m], assumed (2 k l^2 = 150 Nm/rad)
      pivot_travel: 0.05           # l [m], assumed
      output_inertia: 0.0108       # J [kg m^2], report
      output_damping: 0.012        # Dvsa [Nms/rad], report
      belt_stiffness: 894.9        # Kb [Nm/rad] at the output, report
      lever_length: 0.2            # L [m], assumed
      wall_rest: 0.01              # xw0 [m], assumed (contact from r = 0.05 rad)
      wall_rest_std: 0.005         # [m] how well wall_rest is known (1 sigma; 0: exactly)
      sample_rate: 200.0           # [Hz], report
      output_encoder_bits: 10      # [-], report (14 recommended)
      q1_resolution: 1.0e-5        # [m], assumed
      q2_resolution: 4.76e-5       # [rad], assumed (2000 counts/rev, gear 66)
      command_delay: 0.005         # [s], report
      drive_time_constant: 0.004   # [s] first-order velocity lag of the drives, assumed
      q1_min: 0.0145               # [m] pivot travel limits, assumed (Kvsa 900 .. 0.7 Nm/rad)
      q1_max: 0.047
