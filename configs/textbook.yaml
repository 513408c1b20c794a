# Textbook figures (the paper's MECH135 stand-in): train on the split's training families,
# validate on its three held-out families. Produces the shipped model linknet/models/textbook.pt:
#   python train.py --config configs/textbook.yaml
data:
  split: textbook
  seed: 0
joints:
  method: csvm
  foreground: true
foreground:
  fill_holes: false
bodies:
  method: svm4
optimizer:
  constraints: graph
train:
  out: runs/textbook
  checkpoint: linknet/models/textbook.pt
  seed: 0
