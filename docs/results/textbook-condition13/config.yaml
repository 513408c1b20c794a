data:
  split: textbook
  seed: 0
  cache_dir: data
  dataset: null
  test_subsets: []
generator:
  width: 800
  height: 600
  min_joint_distance: 24.0
  margin: 40.0
  partial_mechanism_prob: 0.2
  extra_point_prob: 0.3
  min_plate_aspect: 0.08
  sweep_degrees: 10.0
  full_rotation_prob: 0.0
render:
  textbook_count: 135
  sketchers: 25
  sketches_per_sketcher: 10
  supersample: 2
features:
  window: 64
  cell: 8
  block: 2
  bins: 9
  stride: 4
  interpolate: true
joints:
  method: csvm
  foreground: true
  svm_c: 0.1
  epochs: 30
  negatives_per_image: 60
  hard_negative_rounds: 1
  nms_radius: 20.0
  proposal_threshold: -0.5
  context_scales:
  - 2.0
  - 3.0
  scales:
  - 0.8
  - 1.0
  - 1.25
  scaled_kinds: []
  negative_distance: 24.0
  hard_negatives_per_image: 60
  hard_negative_threshold: -1.0
  weight_holdout: 0.2
  match_radius: 0.02
learned:
  enabled: true
  images: 1000
  seed: 5
  epochs: 24
  width: 24
  crop: 192
  floor: -2.0
  strokes: true
  fit_out_of_subset: true
foreground:
  saturate: 0.01
  dilate: 7
  fill_holes: false
  small_holes: 0.02
  rules: 0.5
bodies:
  method: svm8
  folds: 5
  folds_by_subset: false
  calibrate_by_subset: false
  svm_c: 1.0
  svm_iterations: 200
  balanced: true
  dg_threshold: 0.95
  tg_threshold: 0.25
  geodesic_scale: null
  intensity_floor: 0.02
  paper_white: true
  verifier_images: 200
  verifier_negatives: 0.25
  verifier_train_negatives: 0.3
  verifier_epochs: 12
  verifier_fold_epochs: 0
  verifier_width: 16
optimizer:
  constraints: graph
  engine: exact
  population_factor: 200
  generations: 20
  crossover_prob: 0.9
  mutation_prob: 0.1
  tournament_fraction: 0.02
  runs: 5
  min_joint_distance: 20.0
  body_prior: 1.5
  ordering: feasibility_groundable_then_posterior
  ground: mobility_search
  k_best: 5
  frame_prior: 0.0
  dof: 1
  max_body_joints: 4
  edge_evidence: marginal
  pair_support: 0.0
  ground_evidence: true
  tracer_prior: 3.0
  rerank:
    joints: 0.701
    edges: 0.883
    pairs_out: 1.0
    support_in: 1.0
    support_out: 1.0
    ground: 1.045
    moving: -1.651
    frame: -0.145
    tracers: -2.961
    plates: 0.151
    pivots: -0.096
    weak_joints: -0.068
    pairs_out_count: -0.02
  rerank_pool: 30
train:
  out: runs/textbook
  checkpoint: linknet/models/textbook.pt
  seed: 0
  threads: 2
  validate: true
evaluate:
  conditions:
  - 1
  - 5
  - 9
  - 10
  match_radius: 0.02
  max_images: 0
  train_images: 30
  ground_ground_edges: keep
  ghost_joints: keep
  tensorboard_images: 3
