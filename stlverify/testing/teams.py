"""Chain teams: the paper's robots, ``N`` of them in a row, one phase ``F[0,50] psi``.

Robot ``k`` (1-based) starts at ``(22 + 12 (k - 1), 10)`` with heading 0 and must reach the
disc of radius 10 around ``(22 + 12 (k - 1), 45)`` with its heading within 10 degrees of 45,
while each pair of consecutive robots stays within 15 of each other: ``3N - 1`` predicates
(``N`` discs, ``N`` heading bands, ``N - 1`` distances), each touching one or two robots.
The controller is the bundled paper example's (balanced gain 20, ``delta_u = 50``, split
bands, an auto funnel with ``xi0 = -2/3`` and ``t* = 40``).

``python -m stlverify.testing.teams N [--eta E] > team.toml`` writes one; :func:`chain_team` gives
the text.  The soft-min loses up to ``ln(3N - 1) / eta`` against the exact minimum, so from
about 48 robots ``eta = 1`` leaves ``rho_opt <= 0`` (the spec is refused) and ``eta`` must grow.
"""

from __future__ import annotations

import argparse

__all__ = ["chain_team"]

SPACING = 12.0
START_Y, GOAL_Y = 10.0, 45.0
FIRST_X = 22.0


def chain_team(n: int, eta: float = 1.0) -> str:
    """The TOML text of the chain team of ``n`` robots with soft-min ``eta``.

    Parameters
    ----------
    n : int
        The number of robots, at least 2.
    eta : float
        The soft-min's smoothing parameter.

    Returns
    -------
    str
        A spec :func:`stlverify.load_spec` reads.
    """
    if n < 2:
        raise ValueError(f"a chain team needs at least 2 robots, not {n}")
    xs = [FIRST_X + SPACING * k for k in range(n)]
    lines: list[str] = []
    for k in range(1, n + 1):
        lines += ["[[system.plant]]", 'model = "omnidirectional"', f"components = {{ p{k} = 2, th{k} = 1 }}",
                  "L = 0.2", "R = 0.02"]
    goals = [f"norm(p{k} - [{xs[k - 1]:g}, {GOAL_Y:g}]) < 10" for k in range(1, n + 1)]
    headings = [f"abs(deg(th{k}) - 45) < 10" for k in range(1, n + 1)]
    links = [f"norm(p{k} - p{k + 1}) < 15" for k in range(1, n)]
    psi = " & ".join(goals + headings + links)
    lines += ["[task]", 'formula = "F[0,50] psi"', f"eta = {float(eta)!r}", "[task.define]", f'psi = """{psi}"""',
              "[controller]", "gain = { balanced = 20.0 }", "delta_u = 50.0", 'predicates = "split_bands"',
              "[[controller.phase]]", 'rho_max = "auto"', 'r = "auto"', "t_star = 40.0", "xi0 = -0.6667",
              'gamma_inf = "auto"', 'decay = "auto"', "[initial]"]
    for k in range(1, n + 1):
        lines += [f"p{k} = [{xs[k - 1]!r}, {START_Y!r}]", f"th{k} = 0.0"]
    lines += ["[noise]", 'kind = "zero"']
    return "\n".join(lines) + "\n"


def _main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("n", type=int, help="the number of robots (at least 2)")
    parser.add_argument("--eta", type=float, default=1.0, help="the soft-min's eta (default 1)")
    args = parser.parse_args(argv)
    print(chain_team(args.n, args.eta), end="")


if __name__ == "__main__":
    _main()
