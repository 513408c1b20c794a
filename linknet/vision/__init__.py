"""What the recognizer sees in the image: HOG-like features, the joint detector g1, the foreground
filter h1, geodesic time and distance, and the body detector g2 (sections 5.1-5.2)."""
