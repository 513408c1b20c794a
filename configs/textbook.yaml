# Textbook figures (the paper's MECH135 stand-in): train on the split's training families,
# validate on its three held-out families. Produces the shipped model linknet/models/textbook.pt:
#   python train.py --config configs/textbook.yaml
data:
  split: textbook
  seed: 0
joints:
  method: csvm
  foreground: true
  # Past the paper: train on every image also at 0.8x and 1.25x (pins of every size).
  scales: [0.8, 1.0, 1.25]
learned:
  # Past the paper (issue 15): a small network's pin heat map, trained on 1000 images of the
  # randomized family (never this split's), fused with g1's candidates (linknet.vision.learned)
  enabled: true
  # 24 epochs, not 6: chosen on new images of the training subsets (docs/studies.md
  # 2026-12-25, morning); 11 min of the training on two threads
  epochs: 24
  # and the straight strokes ending at each candidate (linknet.vision.junctions; chosen on new
  # images of the training families, docs/studies.md 2026-12-25)
  strokes: true
  # the fusion's logistic fitted on the candidates of fold CSVMs trained without each image's
  # family, as a held-out family's are, not of the final CSVM that has seen them all
  # (chosen leaving training subsets out: python bench/study_family_out.py; docs/studies.md
  # 2026-12-25, evening)
  fit_out_of_subset: true
foreground:
  fill_holes: false
bodies:
  # ours (issue 15): SVM7's features (SVM4's, the joint a pair's path passes, the straight
  # segment's ink) and the learned pair verifier's logit, on a quadratic map (see README)
  method: svm8
  # of the training images' false pairs the verifier learns from: 0.3 (the time of its six fits;
  # chosen on the held-out subsets, docs/studies.md 2026-12-22)
  verifier_train_negatives: 0.3
optimizer:
  constraints: graph
  # `linknet recognize`: the exact search over calibrated evidence (linknet.structure.exact);
  # evaluate.py's conditions 1-10 run NSGA-II as the paper does
  engine: exact
  # a free end of a plate may be a tracer (a coupler point drawn like a pin) for 3 nats rather
  # than a ground pivot (chosen on new images of the training families, docs/studies.md 2026-12-23)
  tracer_prior: 3.0
  # the search's 30 best answers re-ranked by weights of their score's parts fitted on three sets
  # of new images of the training families (seeds 901, 903, 905: 252 figures, 197 solvable;
  # each set judged by weights fitted on the other two: first answers 162 -> 165, top 5 183 ->
  # 183, user effort lower on all three); refit by python bench/study_ranker.py fit --l2 20
  # (docs/studies.md 2026-12-25, night)
  rerank: {joints: 0.701, edges: 0.883, pairs_out: 1.000, support_in: 1.000, support_out: 1.000,
           ground: 1.045, moving: -1.651, frame: -0.145, tracers: -2.961, plates: 0.151,
           pivots: -0.096, weak_joints: -0.068, pairs_out_count: -0.020}
  rerank_pool: 30
train:
  out: runs/textbook
  checkpoint: linknet/models/textbook.pt
  seed: 0
  # two torch threads (a sum's order, and so the model to the bit, depends on their count)
  threads: 2
