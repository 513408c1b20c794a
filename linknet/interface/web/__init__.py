"""``linknet serve``: correct a recognition in the browser and watch it move (needs the ``web`` extra)."""
