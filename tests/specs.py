"""Spec texts shared by the tests and the benchmarks."""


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
