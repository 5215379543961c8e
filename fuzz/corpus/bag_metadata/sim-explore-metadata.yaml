rosbag2_bagfile_information:
  version: 8
  storage_identifier: "mcap"
  duration:
    nanoseconds: 64300003000
  starting_time:
    nanoseconds_since_epoch: 1767225600000000000
  message_count: 93
  topics_with_message_count:
    - topic_metadata:
        name: "/grasp/trial"
        type: "graspbag_msgs/msg/TrialEvent"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 4
    - topic_metadata:
        name: "/grasp/controller"
        type: "graspbag_msgs/msg/ControllerEvent"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 21
    - topic_metadata:
        name: "/tactile/probe"
        type: "graspbag_msgs/msg/TactileProbe"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: ""
      message_count: 68
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - "fuzz_0.mcap"
  files:
    - path: "fuzz_0.mcap"
      starting_time:
        nanoseconds_since_epoch: 1767225600000000000
      duration:
        nanoseconds: 64300003000
      message_count: 93
  custom_data: {}
  ros_distro: "iron"
