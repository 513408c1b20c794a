# Hand-drawn sketches (the paper's MECHS250 stand-in): 25 sketchers, 3 held out for validation.
# Produces the shipped model linknet/models/sketch.pt:
#   python train.py --config configs/sketch.yaml
data:
  split: sketch
  seed: 0
joints:
  method: csvm
  foreground: true
learned:
  # Past the paper (issue 15): a small network's pin heat map, trained on 1000 images of the
  # randomized family (never this split's), fused with g1's candidates (linknet.vision.learned)
  enabled: true
  # 24 epochs, not 6: chosen on new images of the training subsets (docs/studies.md
  # 2026-12-25, morning); 11 min of the training on two threads
  epochs: 24
  # the fusion's logistic fitted on the candidates of fold CSVMs trained without each image's
  # sketcher, as a held-out sketcher's are, not of the final CSVM that has seen them all
  # (chosen leaving training subsets out: python bench/study_family_out.py; docs/studies.md
  # 2026-12-25, evening)
  fit_out_of_subset: true
foreground:
  fill_holes: true   # section 5.1.2: filling holes helps on sketches
bodies:
  # ours (issue 15): SVM7's features (SVM4's, the joint a pair's path passes, the straight
  # segment's ink) and the learned pair verifier's logit, on a quadratic map (see README)
  method: svm8
  # of the training images' false pairs the verifier learns from: 0.3 (the time of its six fits;
  # chosen on the held-out subsets, docs/studies.md 2026-12-22)
  verifier_train_negatives: 0.3
  # the five fold verifiers (their out-of-fold logits teach SVM8 how far to trust the final one)
  # train 6 epochs, the final one 12: 28 min of training instead of 35, the held-out sketchers'
  # counts unchanged (docs/studies.md 2026-12-22, evening)
  verifier_fold_epochs: 6
optimizer:
  constraints: graph
  # `linknet recognize`: the exact search over calibrated evidence (linknet.structure.exact);
  # evaluate.py's conditions 1-10 run NSGA-II as the paper does
  engine: exact
  # each edge's evidence given both its joints (chosen on new images of the training sketchers:
  # python bench/study_conditional_evidence.py sketch; the textbook families lose by it)
  edge_evidence: conditional
  # and every pair of two used joints brings its score's evidence that both are true, twice
  # (chosen on two selection sets of new images of the training sketchers: python
  # bench/study_pair_support.py sketch; docs/studies.md 2026-12-24, afternoon)
  pair_support: 2.0
  # a free end of a plate may be a tracer (a coupler point drawn like a pin) for 1.5 nats, and
  # the search's 30 best answers are re-ranked by weights of their score's parts fitted on three
  # sets of new images of the training sketchers (seeds 777, 779, 901: 264 images, 195
  # solvable; first answers 142 -> 154, top 5 167 -> 179, each set judged by weights
  # fitted on the other two); refit by python bench/study_ranker.py (docs/studies.md
  # 2026-12-24, evening)
  tracer_prior: 1.5
  rerank: {joints: 0.606, edges: 0.540, pairs_out: 0.891, support_in: 0.380, support_out: 0.302,
           ground: 0.761, moving: -1.031, frame: 0.353, tracers: -1.805, plates: 0.670,
           pivots: 0.163, weak_joints: -0.731, pairs_out_count: 0.380}
  rerank_pool: 30
train:
  out: runs/sketch
  checkpoint: linknet/models/sketch.pt
  seed: 0
  # two torch threads (a sum's order, and so the model to the bit, depends on their count)
  threads: 2
