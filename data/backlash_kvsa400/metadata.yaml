rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    vss_ros.rig: '{"belt_stiffness": 894.9, "command_delay": 0.005, "drive_time_constant":
      0.004, "lever_length": 0.2, "name": "vsaut2", "output_damping": 0.012, "output_encoder_bits":
      10, "output_inertia": 0.0108, "pivot_travel": 0.05, "q1_max": 0.047, "q1_min":
      0.0145, "q1_resolution": 1e-05, "q2_resolution": 4.76e-05, "sample_rate": 200.0,
      "spring_stiffness": 30000.0, "wall_rest": 0.01}'
    vss_ros.scenario: '{}'
  duration:
    nanoseconds: 29995000000
  files:
  - duration:
      nanoseconds: 29995000000
    message_count: 12000
    path: backlash_kvsa400.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 12000
  relative_file_paths:
  - backlash_kvsa400.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 6000
    topic_metadata:
      name: /vsa/joint_states
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 6000
    topic_metadata:
      name: /vsa/command
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  version: 9
