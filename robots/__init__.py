"""Robot models, gaits and controllers. Knows nothing of tuners or operators."""
