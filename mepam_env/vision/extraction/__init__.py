"""Edge lines from camera images: the OpenCV pipeline of noise model 4 (DESIGN.md section 5).

* :mod:`.pipeline`: :func:`extract_leg_lines` (detection or prior, then sub-pixel fits),
  its settings and result;
* :mod:`.leg_detection`: finds each leg's bright band by its vanishing point;
* :mod:`.edge_fit`: sub-pixel edge line of one band side (:mod:`._edge_kernels`);
* :mod:`.cap_fit`: the legs' rounded ends (:mod:`._cap_kernels`).

OpenCV is imported only when an image is processed: this package imports without it.
"""

from .pipeline import DEFAULT_SETTINGS, ExtractionSettings, LineExtraction, extract_leg_lines, line_distance_px

__all__ = ["DEFAULT_SETTINGS", "ExtractionSettings", "LineExtraction", "extract_leg_lines", "line_distance_px"]
