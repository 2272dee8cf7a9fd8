# predictor_node parameters (ROS 2 --params-file format).  Units: metres, seconds, radians.
#   ros2 run tp_promp_ros predictor_node --ros-args --params-file config/predictor.yaml -p model_path:=model.npz
# Ranges and units: `ros2 param describe /predictor_node <name>` or the README's table; the
# tunables (pose_timeout ... max_sigma, not the topics, frames, QoS, model_dir or the work caps
# max_via_points / max_obstacles) can be set live with `ros2 param set`.  Times are node-clock times (use_sim_time: the /clock topic).
predictor_node:
  ros__parameters:
    # Model loaded at start and on ~/reload; a path on model_topic replaces it.  Models are loaded
    # only from model_dir (read-only; '' = the directory of model_path, refused at start if every
    # user may write there, like /tmp): whoever can write there chooses the model, anything
    # outside it (or a FIFO, device, symlink out) is refused.  Not the node's default ('': wait
    # for a model on model_topic or ~/reload): the learner's default file, so that the two
    # shipped files work together.
    model_path: tp_promp_model.npz
    model_dir: ''
    model_topic: /learner_node/model
    # Every object pose must be in this frame; all outputs are in it too.
    fixed_frame: world
    # geometry_msgs/PoseStamped topic per object of the model (an object not listed uses /<object>/pose).
    pose_topics:
      object_a: /object_a/pose
      object_b: /object_b/pose
    pose_qos_depth: 10
    pose_qos_reliability: reliable     # or best_effort
    # A pose counts as current for this many seconds (node clock) after it arrived.
    pose_timeout: 1.0
    # Republish when an object moved more than min_motion (m) or turned more than
    # min_rotation (rad), at most max_rate times per second.
    min_motion: 0.001
    min_rotation: 0.01
    max_rate: 50.0
    # Poses per Path / PoseArray, and 2-sigma ellipsoids on ~/uncertainty.
    n_points: 100
    n_ellipsoids: 10
    # Via-point std (m) of ~/via_points, and of ~/condition when its tolerance is 0.
    via_point_std: 0.01
    # Bounded work per message (read-only): a ~/via_points or ~/obstacles message with more entries
    # is rejected (the previous set stays); n_points x model weights x max_via_points must fit the
    # 50 ms prediction budget (refused with the reason otherwise); ~/condition requests queued
    # while one is served.
    max_via_points: 20
    max_obstacles: 8
    condition_queue_depth: 100
    # Orientation [x, y, z, w] of the published poses when the model is position-only.
    default_orientation: [0.0, 0.0, 0.0, 1.0]
    # ~/obstacles message type: markers (visualization_msgs/MarkerArray of SPHERE markers, radius =
    # half the largest scale) or poses (geometry_msgs/PoseArray, each pose a sphere of obstacle_radius m).
    obstacles_type: markers
    obstacle_radius: 0.05
    # Predictions keep their mean >= obstacle_margin (m) from every obstacle, the per-phase probability of
    # entering one <= collision_level, and move the learned weights by <= max_sigma standard deviations
    # (else: an empty Path and an error in the log).
    obstacle_margin: 0.02
    collision_level: 0.05
    max_sigma: 3.0
    # Online prediction (README, "Following an observed motion"): the gripper's pose topic
    # (read-only; '' = off, the scene alone).  Its motion starts when it is observed_motion_threshold
    # (m) from its rest and ends when it stays within it for observed_rest_time (s); while it moves,
    # ~/path is the rest of the motion, re-estimated at most observed_rate times a second (and at
    # most half the node's time); a pose faster than observed_max_speed (m/s) is a jump, refused
    # (jumps that agree with each other for observed_rest_time start over where they lead).  An
    # object ends it beyond min_motion / min_rotation and 4x its jitter (measured on its stream).
    observed_topic: ''
    observed_type: PoseStamped          # or TransformStamped
    observed_motion_threshold: 0.01
    observed_rest_time: 1.0
    observed_rate: 10.0
    observed_max_speed: 5.0
