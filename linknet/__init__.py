"""linknet: recognize planar pin-jointed linkages in images and make them move."""

import os

# The optimizer and the geodesic search do many tiny matrix products; a threaded BLAS makes those
# several times slower on a small machine. Set before numpy loads; a user's own setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

__version__ = "0.1.0"
