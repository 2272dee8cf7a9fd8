# learner_node parameters (ROS 2 --params-file format).  Units: metres, seconds.
#   ros2 run tp_promp_ros learner_node --ros-args --params-file "$(python -m tp_promp_ros.share learner.yaml)" -p bag_path:=/my/bags
# Every value here is also the node's default; the README's table lists them all.
learner_node:
  ros__parameters:
    # A bag, or a directory of bags (one recording per bag; sqlite3 or mcap).
    bag_path: ''
    # Model file written atomically after each successful training, announced on ~/model.
    model_path: tp_promp_model.npz
    # Gripper pose: geometry_msgs/PoseStamped or TransformStamped.
    gripper_topic: /gripper/pose
    # Objects in model order, and the geometry_msgs/PoseStamped topic of each.
    objects: [object_a, object_b]
    object_topics:
      object_a: /object_a/pose
      object_b: /object_b/pose
    # The motion starts when the gripper is this far (m) from its first pose; each object's
    # pose is the robust average (median) of its messages before that.  (With preprocess the
    # demo itself is cropped by the pipeline's gripper-speed segmentation.)
    motion_threshold: 0.01
    # Hz: the rate the gripper tracker sampled at, for recordings whose stamps are not their
    # sample times (an export that re-stamped them, a clock coarser than the tracker): message
    # i of each bag is put at i / sample_rate s.  0.0 = the header stamps, repeated ones merged.
    sample_rate: 0.0
    # Basis: Gaussian RBFs (width in phase units, 0.0 = centre spacing) plus polynomial terms;
    # n_rbf 1..800, poly_order -1..3, and dims x frames x (n_rbf + poly_order + 1) at most 2400.
    n_rbf: 21
    rbf_width: 0.0
    poly_order: 3
    # 'em' (EM with a MAP prior) or 'ridge' (per-demo least squares).
    learner: em
    # true: learn position + orientation quaternion (7-D); false: position only.
    orientation: false
    # Mixture components for multi-modal demos: 1 = one ProMP, 0 = chosen over 1..4 by held-out likelihood.
    n_components: 1
    # true: also consider each object pair's frame (origin at one object, x towards the other)
    # and keep, per object, the frame in which the demos cluster tightest.
    paired_frames: false
    # Frame set: objects (each object's own frame), selected (the same as paired_frames: true),
    # all (each object's own frame and every ordered pair frame o->o2).
    frames: objects
    # true: choose frames, n_rbf and (with preprocess) cropping / DTW alignment on or off by
    # leave-one-demo-out error on the demos (3 or more; progress and the table in the log and in
    # the model's training summary); false: use frames, n_rbf and preprocess as set here.
    auto: true
    # With auto: the simplest candidate (least preprocessing, fewest frames, fewest RBFs) whose mean
    # held-out error is within this many paired standard errors of the lowest is taken; 0 takes
    # the lowest mean.
    auto_margin: 0.75
    # true: choose how far the predictor trusts an observed motion (its observed_topic) by
    # leave-one-demo-out on the demos the model is fit on (3 or more; at most 10 held out),
    # stored in the model file; false: the uncalibrated trust (README: Following an observed motion).
    calibrate_observation: true
    # true: preprocess the recordings (TP-ProMP paper sec. II-B/C): crop each to the motion (gripper
    # speed with hysteresis), resample, remove outliers, align; the report table is logged and saved
    # in the model's training summary.  false: one demo per bag as recorded.
    preprocess: true
    # With preprocess: split each bag at the gripper's rests into several demos, named <bag>/0, <bag>/1, ...
    # (they share the bag's object poses, averaged before its first motion).
    split_recordings: false
    # With preprocess: common time step of the demos (s); the paper uses 0.08.  A demo of more
    # than 2000 samples at this step is dropped with the reason.
    resample_dt: 0.08
    # With preprocess: 'dtw' (warp each demo onto the median-duration one, cost = gripper speed
    # difference) or 'normalize' (plain time normalization, no warping).
    alignment: dtw
    # With preprocess: a demo whose start or end point lies more than this many standard deviations
    # from the others' mean is removed, repeatedly; 0.0 = no outlier removal.
    outlier_sigma: 3.0
    # With preprocess: a motion must exceed this gripper speed (m/s) and lasts while the speed stays
    # above half of it; a recording that never does is dropped as 'no motion' (lower it for slow demos).
    speed_threshold: 0.06
    # Fewest demos to train on after reading and preprocessing; fewer: ERROR, the model file stays.
    min_demos: 4
    # Most demos to train on (read from the bags); more: ERROR, training refused, the model file
    # stays.  auto validates every candidate on all of them: about 7 - 11 s for 50 demos on 2 cores.
    max_demos: 60
    # With auto, where they repay starting them (more than 10 demos, or a first round of fits
    # over 1 s, as a 7-D mixture's): processes the validation's fits run in, at nice +10 so the
    # predictor keeps its cores; 0: one per core the learner may use, 1: in the learner.
    training_workers: 0
    # With preprocess: outlier removal runs only on at least this many demos (a 3-sigma test on a
    # handful of demos mostly removes genuine ones) ...
    outlier_min_set: 8
    # ... and removes at most this fraction of them (rounded down), never leaving fewer than min_demos.
    outlier_max_fraction: 0.25
