"""Spec texts shared by the tests (the box spec is :func:`stlverify.testing.scenario.box_spec`)."""

import re
from pathlib import Path

from stlverify.testing.scenario import box_spec as box  # noqa: F401  (the tests' name for it)

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_three_robots.toml"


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
