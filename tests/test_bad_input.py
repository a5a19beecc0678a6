"""Malformed and out-of-fragment specs: each gives its exact message and exit code 2."""

import subprocess
import sys

import pytest
from hypothesis import given, settings, strategies as st

from stlverify.cli import main
from stlverify.core.errors import StlVerifyError
from stlverify.control.spec import loads_spec

BASE = '''[[system.plant]]
model = "single_integrator"
components = { p = 2 }

[task]
formula = "F[0,10] norm(p - [1, 2]) < 3"
eta = 1.0

[controller]
gain = 1.0
delta_u = 0.5

[[controller.phase]]
rho_max = 2.0
r = 0.5
t_star = 8.0

[initial]
p = [0.0, 0.0]
'''

FORMULA = 'formula = "F[0,10] norm(p - [1, 2]) < 3"'
PSI = 'norm(p - [1, 2]) < 3"'
PHASE1 = "phase 1 (F[0,10] (norm(p - [1, 2]) < 3))"
OUTSIDE = ("is outside the control fragment (paper eq. (3)): use F[a,b] psi or G[a,b] psi with a non-temporal psi, "
           "a conjunction of such operators with disjoint intervals (theta_s1), or F[c1,d1](psi1 & F[c2,d2](psi2 & ...)) "
           "(theta_s2); other formulas can still be monitored")

CASES = {
    "toml_syntax": ([("eta = 1.0", "eta 1.0")],
                    "{f}: not valid TOML: Expected '=' after a key in a key/value pair (at line 7, column 5)"),
    "formula_syntax": ([(PSI, 'norm(p - [1, 2] < 3"')],
                       "{f}: task.formula: line 1, column 25: expected ')' closing norm(...), found '<'\n"
                       "    F[0,10] norm(p - [1, 2] < 3\n                            ^"),
    "unknown_name": ([(PSI, 'norm(q - [1, 2]) < 3"')],
                     "{f}: task.formula: line 1, column 14: unknown name 'q'; the state has p\n"
                     "    F[0,10] norm(q - [1, 2]) < 3\n                 ^"),
    "wrong_dimension_in_formula": ([(PSI, 'norm(p - [1, 2, 3]) < 3"')],
                                   "{f}: task.formula: line 1, column 16: dimension mismatch: 2 and 3 components on "
                                   "either side of '-'\n    F[0,10] norm(p - [1, 2, 3]) < 3\n                   ^"),
    "b_less_than_a": ([("F[0,10]", "F[10,0]")],
                      "{f}: task.formula: line 1, column 2: interval [10,0] has b < a; write [0,10] or fix the bounds\n"
                      "    F[10,0] norm(p - [1, 2]) < 3\n     ^"),
    "negated_non_affine_predicate": ([(FORMULA, 'formula = "F[0,10] (norm(p - [1, 2]) < 3 & norm(p) > 1)"')],
                                     "{f}: task.formula: '!(norm(p) < 1)' negates a ball predicate: -h is convex, not "
                                     "concave, so the control law cannot use it (Assumption 4.1). Only affine predicates "
                                     "may be negated; monitoring still accepts it"),
    "unbounded_superlevel_set": ([(PSI, 'abs(p[0] - 1) < 3"')],
                                 "{f}: phase 1 (F[0,10] (abs(p[0] - 1) < 3)): the set rho^psi(x) >= 0 is unbounded in "
                                 "p[1] (Assumption 4.2): add predicates that confine these components"),
    "rho_opt_not_positive": ([("F[0,10] " + PSI, 'F[0,10] (norm(p - [1, 2]) < 3 & norm(p - [9, 2]) < 3)"')],
                             "{f}: phase 1 (F[0,10] (norm(p - [1, 2]) < 3 & norm(p - [9, 2]) < 3)): rho_opt = -1.69315 "
                             "<= 0 (Assumption 3): psi cannot be satisfied robustly with eta = 1; relax the predicates "
                             "or raise eta"),
    # rho_max at the optimum: below it (7) needs chi > 0, above it the tolerance of the optimiser
    "infeasible_rho_max": ([("rho_max = 2.0", "rho_max = 3.000001")],
                           "{f}: " + PHASE1 + ": rho_max = 3.000001 is infeasible: condition (7) needs max(0, rho(x0)) = "
                           "0.763932 < rho_max <= rho_opt - chi < rho_opt = 3, or rho_max >= rho_opt + 3e-06 (above "
                           "the optimum, docs/funnel-above-optimum.md); choose rho_max in one of those ranges"),
    "unicycle_plant": ([('model = "single_integrator"\ncomponents = { p = 2 }', 'model = "unicycle"\ncomponents = { p = 2, th = 1 }'),
                        ("p = [0.0, 0.0]", "p = [0.0, 0.0]\nth = 0.0")],
                       "error: Assumption 1 fails for the unicycle (n=3, m=2) plant: the unicycle has 2 inputs for 3 "
                       "states, so g(x) g(x)^T (3 x 3, rank 2) is singular at every x: it cannot move sideways "
                       "(nonholonomic). Use the omnidirectional robot, or a single integrator for the position only"),
    "missing_task_section": ([('[task]\n' + FORMULA + '\neta = 1.0\n', '')],
                             "{f}: the [task] section is missing; see docs/spec-format.md for its keys"),
    "missing_delta_u": ([("delta_u = 0.5\n", "")], "{f}: controller.delta_u is missing"),
    "gain_of_wrong_type": ([("gain = 1.0", 'gain = "fast"')],
                           "{f}: controller.gain: expected a number k > 0, one number > 0 per input, a symmetric "
                           "positive definite matrix, or {{ balanced = c }}, got 'fast' (text)"),
    "gain_matrix_of_wrong_size": ([("gain = 1.0", "gain = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]")],
                                  "{f}: controller.gain: a gain matrix must be 2 x 2 (the plant has 2 inputs) with finite "
                                  "entries, got shape 3 x 3"),
    "gain_matrix_not_symmetric": ([("gain = 1.0", "gain = [[1.0, 0.5], [0.0, 1.0]]")],
                                  "{f}: controller.gain: the gain matrix must be symmetric, but entry (1, 2) = 0.5 differs "
                                  "from (2, 1) = 0.0"),
    "gain_matrix_not_positive_definite": ([("gain = 1.0", "gain = [[1.0, 2.0], [2.0, 1.0]]")],
                                          "{f}: controller.gain: the gain matrix must be positive definite, but its "
                                          "smallest eigenvalue is -1; a K that is not positive definite can push rho the "
                                          "wrong way (rho' contains -eps grad rho^T g K g^T grad rho)"),
    "gain_per_input_wrong_count": ([("gain = 1.0", "gain = [1.0, 2.0, 3.0]")],
                                   "{f}: controller.gain: one gain per input needs 2 finite numbers > 0 (the plant has 2 "
                                   "inputs), got [1.0, 2.0, 3.0]"),
    "gain_balanced_not_positive": ([("gain = 1.0", "gain = { balanced = 0.0 }")],
                                   "{f}: controller.gain.balanced: expected a number > 0 (the rate of each state component "
                                   "in rho), got 0.0"),
    "gain_table_unknown_key": ([("gain = 1.0", "gain = { balance = 2.0 }")],
                               "{f}: controller.gain: a gain table must be {{ balanced = c }} with the rate c > 0, got keys "
                               "balance"),
    "xi0_outside_the_funnel": ([("t_star = 8.0", "t_star = 8.0\nxi0 = -1.5")],
                               "{f}: controller.phase[1].xi0: expected a number in (-1, 0), the funnel's inside "
                               "(xi0 = -1/2 is what \"auto\" gamma0 gives), got -1.5"),
    "xi0_and_gamma0": ([("t_star = 8.0", "t_star = 8.0\nxi0 = -0.6\ngamma0 = 3.0")],
                       "{f}: controller.phase[1].xi0: give gamma0 or xi0, not both (xi0 sets gamma0 = "
                       "(rho_max - rho0) / -xi0)"),
    "gain_not_positive": ([("gain = 1.0", "gain = -2.0")],
                          "{f}: controller.gain: a scalar gain must be a finite number > 0, got -2.0"),
    "misspelt_key": ([("gain = 1.0", "gian = 1.0")],
                     "{f}: [controller] has unknown key(s) gian; `gian`: did you mean `gain`?; known keys here: "
                     "delta_u, gain, phase, predicates, rho_max_side"),
    "misspelt_required_key": ([("delta_u = 0.5", "delat_u = 0.5")],
                              "{f}: controller.delta_u is missing; the table has the unknown key `delat_u`: did you "
                              "mean `delta_u`?"),
    "initial_state_missing_component": ([("p = [0.0, 0.0]", "q = [0.0, 0.0]")],
                                        "{f}: initial: component 'p' is missing; give it 2 value(s)"),
    "initial_state_wrong_dimension": ([("p = [0.0, 0.0]", "p = [0.0, 0.0, 1.0]")],
                                      "{f}: initial.p: expected 2 number(s), got [0.0, 0.0, 1.0]"),
    "linear_plant_A_wrong_shape": ([('model = "single_integrator"', 'model = "linear"\nA = [[0.0, 1.0]]\nB = [[1.0, 0.0], [0.0, 1.0]]')],
                                   "{f}: system.plant[1].A: expected a 2 x 2 matrix for the 2 states of the components, got 1 x 2"),
    "omnidirectional_wrong_components": ([('model = "single_integrator"', 'model = "omnidirectional"')],
                                         "{f}: system.plant[1].components: the omnidirectional robot has 3 states "
                                         "(position 2, heading 1), the components give 2"),
    "phase_table_count_mismatch": ([("t_star = 8.0\n", "t_star = 8.0\n\n[[controller.phase]]\nr = 0.1\n")],
                                   "{f}: controller.phase: the task has 1 phase(s) but 2 [[controller.phase]] table(s) are "
                                   "given; give one per temporal operator, in time order"),
    "disjunction_in_task": ([(PSI, 'norm(p - [1, 2]) < 3 | p[0] >= 4"')],
                            "{f}: task.formula: 'F[0,10] (norm(p - [1, 2]) < 3) | p[0] - 4 >= 0' " + OUTSIDE),
    "until_in_task": ([(FORMULA, 'formula = "p[0] >= 0 U[0,10] norm(p - [1, 2]) < 3"')],
                      "{f}: task.formula: '(p[0] >= 0) U[0,10] (norm(p - [1, 2]) < 3)' " + OUTSIDE),
    "overlapping_phases": ([(FORMULA, 'formula = "F[0,10] norm(p - [1, 2]) < 3 & G[5,12] norm(p) < 9"')],
                           "{f}: task.formula: 'F[0,10] (norm(p - [1, 2]) < 3)' and 'G[5,12] (norm(p) < 9)' overlap in "
                           "time: theta_s1 needs b_k <= a_(k+1) (10 > 5); merge them into one psi or separate the intervals"),
    "no_temporal_operator": ([(FORMULA, 'formula = "norm(p - [1, 2]) < 3"')],
                             "{f}: task.formula: 'norm(p - [1, 2]) < 3' has no temporal operator: a task is F[a,b] psi, "
                             "G[a,b] psi, a conjunction of them (theta_s1) or a nested F[c,d](psi & F[...](...)) (theta_s2)"),
    "unknown_noise_kind": ([("[initial]", '[noise]\nkind = "gaussian"\n\n[initial]')],
                           "{f}: noise.kind: 'gaussian' is not one of 'zero', 'piecewise_constant', 'sinusoids', 'worst_case'"),
    "negative_noise_bound": ([("[initial]", '[noise]\nkind = "piecewise_constant"\nbound = -1.0\n\n[initial]')],
                             "{f}: noise.bound: expected a number >= 0, got -1.0"),
    "negative_eta": ([("eta = 1.0", "eta = -1.0")], "{f}: task.eta: expected a positive number, got -1.0"),
    "r_not_below_rho_max": ([("r = 0.5", "r = 2.0")],
                            "{f}: " + PHASE1 + ": r = 2 must lie in (0, rho_max) = (0, 2) (condition (8))"),
    "t_star_outside_window": ([("t_star = 8.0", "t_star = 12.0")],
                              "{f}: " + PHASE1 + ": t_star = 12 lies outside [a, b] = [0, 10] (condition (6))"),
    "component_declared_twice": ([('components = { p = 2 }', 'components = { p = 2 }\n\n[[system.plant]]\n'
                                   'model = "single_integrator"\ncomponents = { p = 1 }')],
                                 "{f}: system.plant components: component 'p' is declared twice"),
    "reserved_component_name": ([('components = { p = 2 }', 'components = { p = 2, F = 1 }')],
                                "{f}: system.plant components: component name 'F' is a reserved word of the formula "
                                "syntax; rename it"),
    "dimension_not_an_integer": ([('components = { p = 2 }', 'components = { p = 2.5 }')],
                                 "{f}: system.plant[1].components.p: dimension must be a positive integer, got 2.5"),
    "initial_state_at_the_optimum": ([("p = [0.0, 0.0]", "p = [1.0, 2.0]")],
                                     "{f}: " + PHASE1 + ": rho_max = 2 is infeasible: condition (7) needs max(0, "
                                     "rho(x0)) = 3 < rho_max <= rho_opt - chi < rho_opt = 3, or rho_max >= rho_opt + "
                                     "3e-06 (above the optimum, docs/funnel-above-optimum.md); choose rho_max in one of "
                                     "those ranges"),
}


def _write(tmp_path, name, edits):
    text = BASE
    for old, new in edits:
        assert old in text, (name, old)
        text = text.replace(old, new, 1)
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return path


def test_the_base_spec_is_valid(tmp_path, capsys):
    assert main(["spec", str(_write(tmp_path, "base", []))]) == 0


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_spec_gives_its_message_and_exit_code_2(name, tmp_path, capsys):
    edits, message = CASES[name]
    path = _write(tmp_path, name, edits)
    assert main(["spec", str(path)]) == 2
    err = capsys.readouterr().err
    expected = message.format(f=path) if message.startswith("{f}") else message[len("error: "):]
    assert err == f"error: {expected}\n"
    assert "Traceback" not in err


def test_missing_file_and_bad_usage_exit_2(tmp_path, capsys):
    assert main(["spec", str(tmp_path / "nope.toml")]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'nope.toml'}: no such file\n"
    with pytest.raises(SystemExit) as e:
        main(["spec"])
    assert e.value.code == 2


@pytest.mark.parametrize("name", ["formula_syntax", "unicycle_plant", "misspelt_key"])
def test_the_installed_command_exits_2_without_traceback(name, tmp_path):
    path = _write(tmp_path, name, CASES[name][0])
    proc = subprocess.run([sys.executable, "-m", "stlverify", "spec", str(path)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: ") and "Traceback" not in proc.stderr
    assert proc.stdout == ""


toml_values = st.recursive(
    st.one_of(st.booleans(), st.integers(-5, 5), st.floats(-1e3, 1e3, allow_nan=False), st.text(max_size=8)),
    lambda c: st.one_of(st.lists(c, max_size=3), st.dictionaries(st.sampled_from(["a", "p", "x"]), c, max_size=3)),
    max_leaves=6)


def _toml(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').encode("unicode_escape").decode().replace('\\\\"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {_toml(x)}" for k, x in v.items()) + " }"


KEYS = {
    "system.plant": ["model", "components", "A", "B", "L", "R"],
    "task": ["formula", "eta", "define"],
    "controller": ["gain", "delta_u", "predicates", "phase"],
    "initial": ["p", "q"],
    "noise": ["kind", "bound", "seed", "hold", "frequencies"],
}


@settings(max_examples=300)
@given(st.data())
def test_arbitrary_toml_raises_only_stlverify_errors(data):
    lines = BASE.splitlines()
    # replace a random value of the valid spec by an arbitrary one, or add an arbitrary key
    section = data.draw(st.sampled_from(sorted(KEYS)))
    key = data.draw(st.sampled_from(KEYS[section]))
    value = _toml(data.draw(toml_values))
    header = "[[system.plant]]" if section == "system.plant" else f"[{section}]"
    out, placed, current = [], False, None
    for line in lines:
        if line.startswith("["):
            current = line
        if current == header and line.split("=")[0].strip() == key and not placed:
            out.append(f"{key} = {value}")
            placed = True
        else:
            out.append(line)
    text = "\n".join(out) + "\n"
    if not placed:
        text = text.replace(header + "\n", f"{header}\n{key} = {value}\n", 1) if header in text else \
            text + f"\n{header}\n{key} = {value}\n"
    try:
        loads_spec(text, source="fuzz.toml")
    except StlVerifyError:
        pass


@settings(max_examples=300)
@given(st.text(max_size=200))
def test_arbitrary_text_as_spec_raises_only_stlverify_errors(text):
    try:
        loads_spec(text, source="fuzz.toml")
    except StlVerifyError:
        pass
