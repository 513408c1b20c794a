"""The user's end: the ``linknet`` command and recognition of image files."""
