"""Robot models, gaits and controllers. Knows nothing of tuners or operators."""

from pathlib import Path

from robots.kernel_cache import drop_stale_kernel_cache

drop_stale_kernel_cache(Path(__file__).parent)
