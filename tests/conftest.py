import os

import torch

# Tests run on a 2-core CI machine: one torch thread keeps parallel work predictable.
torch.set_num_threads(1)
os.environ.setdefault("LINKNET_TEST", "1")
