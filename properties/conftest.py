from pathlib import Path

#: the project's counterexample store (the pytest plugin writes here too, by default)
STORE = Path(__file__).resolve().parents[1] / "counterexamples"
