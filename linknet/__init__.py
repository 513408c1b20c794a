"""linknet: recognize planar pin-jointed linkages in images and make them move."""

__version__ = "0.1.0"
