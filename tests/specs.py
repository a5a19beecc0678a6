"""Spec texts shared by the tests and the benchmarks."""

import re
from pathlib import Path

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"


def box(horizon: float) -> str:
    """A single integrator in the plane, from the origin to the box ``[1, 5]^2`` within
    ``horizon``, gain 1, ``delta_u = 1``."""
    return f"""[[system.plant]]
model = "single_integrator"
components = {{ x = 2 }}

[task]
formula = "F[0,{horizon:g}] (x[0] > 1 & x[1] > 1 & x[0] < 5 & x[1] < 5)"
eta = 1.0

[controller]
gain = 1.0
delta_u = 1.0

[initial]
x = [0.0, 0.0]
"""


def paper(*, gain: str | None = None, auto_funnels: bool = False) -> str:
    """The paper's example, with its ``controller.gain`` replaced by ``gain`` (TOML text) and,
    with ``auto_funnels``, every phase's ``xi0`` back to the "auto" ``gamma0`` (the run starts at
    xi = -1/2): ``paper(gain="1.0", auto_funnels=True)`` is the law as printed,
    ``paper(gain="20000.0", auto_funnels=True)`` the scalar-gain law before the gain matrix."""
    text = PAPER.read_text()
    if gain is not None:
        text, n = re.subn(r"^gain = .*$", f"gain = {gain}", text, flags=re.M)
        assert n == 1, "the example's controller.gain line changed: update tests/specs.py"
    if auto_funnels:
        text, n = re.subn(r"^xi0 = [-0-9.]+", 'gamma0 = "auto"', text, flags=re.M)
        assert n == 2, "the example's xi0 lines changed: update tests/specs.py"
    return text
