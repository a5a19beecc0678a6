"""The worked examples of systems no built-in model covers stay true: each assesses, and
``stlverify check EXAMPLE --controller etc-path`` holds on it (two examples each here; the
examples' own comments give the full command, which draws ten)."""

from pathlib import Path

import pytest

from stlverify.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
OWN_SYSTEMS = ("two_link_arm", "vehicle_in_a_current", "harvested_populations")


@pytest.mark.parametrize("name", OWN_SYSTEMS)
def test_each_worked_example_is_assessed_and_checked(name, tmp_path, capsys):
    path = EXAMPLES / f"{name}.toml"
    assert f"stlverify check examples/{name}.toml --controller etc-path" in path.read_text()
    assert main(["spec", str(path)]) == 0
    assert main(["check", str(path), "--controller", "etc-path", "--max-examples", "2", "--quiet",
                 "--store", str(tmp_path / "cx")]) == 0
    assert "all properties hold" in capsys.readouterr().out


def test_the_team_example_is_the_generators_and_is_assessed(capsys):
    from stlverify.testing.teams import chain_team

    path = EXAMPLES / "chain_team_24.toml"
    body = "".join(line for line in path.read_text().splitlines(keepends=True) if not line.startswith("#")).lstrip()
    assert body == chain_team(24)
    assert main(["spec", str(path)]) == 0
