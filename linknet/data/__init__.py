"""Labelled images: the SPEC label format, the renderer of textbook figures and sketches, the
generated splits and contact sheets."""
