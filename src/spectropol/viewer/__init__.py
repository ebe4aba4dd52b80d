"""Self-contained per-scene viewer pages (``results/products/<scene>/viewer.html``).

``data`` gathers the layers and the sampled per-pixel data of a scene's products, ``page``
renders them into one HTML file with an inline canvas script (no library, no network).
"""

from .data import MAX_DATA_BYTES, MAX_DISPLAY_PX, ViewerData, data_step, viewer_data
from .page import MAX_PAGE_BYTES, build_viewer, render_page

__all__ = [
    "MAX_DATA_BYTES",
    "MAX_DISPLAY_PX",
    "MAX_PAGE_BYTES",
    "ViewerData",
    "build_viewer",
    "data_step",
    "render_page",
    "viewer_data",
]
