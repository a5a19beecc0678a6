"""The foundation every layer uses: the one error tree, outward-rounded interval arithmetic, and
the check that keeps each package's ``__all__`` in step with its modules.
"""

from __future__ import annotations

from .errors import (AssumptionError, FragmentError, FunnelError, ParseError, PlantError, SpecError, StlVerifyError,
    TraceError)
from .intervals import (Interval, TRANSCENDENTAL_ULPS, point_matmul, scalar_add, scalar_div, scalar_down, scalar_exp,
    scalar_log, scalar_mul, scalar_trig, scalar_up, sum_up)
from .surface import check_exports
from .version import __version__

__all__ = [
    "AssumptionError", "FragmentError", "FunnelError", "Interval", "ParseError", "PlantError", "SpecError",
    "StlVerifyError", "TRANSCENDENTAL_ULPS", "TraceError", "__version__", "check_exports", "point_matmul",
    "scalar_add", "scalar_div", "scalar_down", "scalar_exp", "scalar_log", "scalar_mul", "scalar_trig",
    "scalar_up", "sum_up",
]

check_exports(__name__, __all__, ('errors', 'intervals', 'surface', 'version'))
