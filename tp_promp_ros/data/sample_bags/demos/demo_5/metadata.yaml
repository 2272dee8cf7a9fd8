rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 3333333333
  files:
  - duration:
      nanoseconds: 3333333333
    message_count: 154
    path: demo_5.mcap
    starting_time:
      nanoseconds_since_epoch: 1699999999500000000
  message_count: 154
  relative_file_paths:
  - demo_5.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1699999999500000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 34
    topic_metadata:
      name: /object_a/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 34
    topic_metadata:
      name: /object_b/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  - message_count: 86
    topic_metadata:
      name: /gripper/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/PoseStamped
      type_description_hash: 
        RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8
  version: 9
