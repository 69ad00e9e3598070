"""Visual perception (thesis ch. 5.2–5.3): the multi-resolution fovea, Gaussian-derivative
features, the disparity-vergence baseline and the resolution of attention requests into world
points."""
