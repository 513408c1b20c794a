"""The user's end: the ``linknet`` command and recognition of image files."""

#: The shipped models (``linknet/models/STYLE.pt``): ``both``, the default, one model for
#: figures and sketches alike trained on both splits' training subsets; and each split's own.
STYLES = ("both", "textbook", "sketch")
DEFAULT_STYLE = "both"
