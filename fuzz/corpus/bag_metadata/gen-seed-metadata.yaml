rosbag2_bagfile_information:
  version: 8
  storage_identifier: "mcap"
  duration:
    nanoseconds: 21000000
  starting_time:
    nanoseconds_since_epoch: 1700000000001000000
  message_count: 22
  topics_with_message_count:
    - topic_metadata:
        name: "/tactile/probe"
        type: "graspbag_msgs/msg/TactileProbe"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: "RIHS01_3a37dc99518775440590602f44f50bd8a5c28eacd275475195bfc8b2525fa149"
      message_count: 9
    - topic_metadata:
        name: "/grasp/controller"
        type: "graspbag_msgs/msg/ControllerEvent"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: "RIHS01_27a6c94a801e616911c60ed74cb6479dd56e70a33d12b0a029914458b5a0fd38"
      message_count: 5
    - topic_metadata:
        name: "/grasp/trial"
        type: "graspbag_msgs/msg/TrialEvent"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: "RIHS01_33c8fd10565a67c3c2f777d3ad210e6cc680a6e98705e96420179a1f2d80d23f"
      message_count: 5
    - topic_metadata:
        name: "/camera/label"
        type: "std_msgs/msg/String"
        serialization_format: "cdr"
        offered_qos_profiles: "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false"
        type_description_hash: "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
      message_count: 3
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - "fuzz_0.mcap"
  files:
    - path: "fuzz_0.mcap"
      starting_time:
        nanoseconds_since_epoch: 1700000000001000000
      duration:
        nanoseconds: 21000000
      message_count: 22
  custom_data: {}
  ros_distro: "iron"
