# One model for every style (issue 15), measured and not shipped (docs/studies.md 2026-12-23 and
# 2026-12-25, night): the textbook split's seven training families and the sketch split's 22
# training sketchers together, validated on both splits' held-out subsets. 33 min on 2 cores:
#   python train.py --config configs/both.yaml
# With the shipped configs' settings it loses to each split's model on new images of that split's
# training subsets (first answers 156 against 162 of the figures, 149 against 162 of the
# sketches), so `linknet recognize` keeps its --style.
data:
  split: both
  seed: 0
joints:
  method: csvm
  foreground: true
  # every image also at 0.8x and 1.25x (chosen over 1x alone, and over rescaling only the
  # textbook figures, joints.scaled_kinds, on new images of the training subsets)
  scales: [0.8, 1.0, 1.25]
learned:
  enabled: true
  # as the shipped configs since 2026-12-25: 24 epochs, the strokes, the fusion fitted out of subset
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
train:
  out: runs/both
  checkpoint: runs/both/both.pt
  seed: 0
  # two threads, as the shipped configs (docs/studies.md 2026-12-25, morning)
  threads: 2
