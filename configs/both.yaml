# One model for every style (issue 15), the default of `linknet recognize`: the textbook split's
# seven training families and the sketch split's 22 training sketchers together (six sketches a
# sketcher, so that figures are 42 % of the images), validated on both splits' held-out subsets.
# Produces the shipped model linknet/models/both.pt, in 26 min on 2 cores:
#   python train.py --config configs/both.yaml
# Chosen on new images of the training subsets (docs/studies.md 2026-12-25, late): against each
# split's own model, first answers 161 against 165 of the figures and 165 against 162 of the
# sketches; with ten sketches a sketcher 157 and 156.
data:
  split: both
  seed: 0
render:
  # six of the ten sketches a sketcher (the first six: the same images), not ten: figures and
  # sketches nearer even (first answers on the selection sets 157 -> 161 figures, 156 -> 165
  # sketches), and 26 min of training instead of 33
  sketches_per_sketcher: 6
joints:
  method: csvm
  foreground: true
  # every image also at 0.8x and 1.25x (chosen over 1x alone, and over rescaling only the
  # textbook figures, joints.scaled_kinds, on new images of the training subsets)
  scales: [0.8, 1.0, 1.25]
learned:
  enabled: true
  # as the split configs: 24 epochs, the strokes, the fusion fitted out of subset
  epochs: 24
  strokes: true
  fit_out_of_subset: true
foreground:
  fill_holes: false
bodies:
  method: svm8
  verifier_train_negatives: 0.3
  verifier_fold_epochs: 6
optimizer:
  constraints: graph
  engine: exact
  tracer_prior: 3.0
  # the search's 30 best answers re-ranked by weights of their score's parts fitted on the six
  # selection sets of new images of the training subsets (seeds 901/903/905 figures, 901/777/779
  # sketches); each set judged by weights fitted on the other five: first answers 157 -> 161 of
  # 195 solvable figures and 165 -> 165 of 216 sketches, top 5 180 -> 181 and 188 -> 190;
  # refit by python bench/study_ranker.py fit --l2 5 (the marginal score: the conditional one
  # gave 163 and 162)
  rerank: {joints: 0.551, edges: 0.912, pairs_out: 1.000, support_in: 1.000, support_out: 1.000,
           ground: 1.022, moving: -1.606, frame: -0.083, tracers: -2.636, plates: 0.413,
           pivots: 0.200, weak_joints: -0.466, pairs_out_count: -0.347}
  rerank_pool: 30
train:
  out: runs/both
  checkpoint: linknet/models/both.pt
  seed: 0
  # two torch threads (a sum's order, and so the model to the bit, depends on their count)
  threads: 2
