"""An arm in a file: written with its fields' docs, read back the same,
named by a sweep file or run by ``flexquant two-link --scenario``; a file
of the other model is told apart in one line."""

from __future__ import annotations

import csv
import subprocess
import sys

import flexquant as fq
import pytest
from flexquant.cli import main
from flexquant.errors import ConfigFileError, InvalidParameterError
from flexquant.sweeps import SweepSpec


def coupled() -> fq.TwoLinkScenario:
    """The preset with one law across both joints, its stages partly
    removed, its link 2 bent at the start."""
    law = fq.ArmExpression(
        command_1="-1.4*(theta_1 - theta_d_1) - 1.3*theta_dot_1",
        command_2="-0.3*(theta_2 - theta_d_2) - 0.28*theta_dot_2 - ki*z",
        params={"ki": 0.1},
        states={"z": ("theta_2 - theta_d_2", 0.0)},
    )
    arm = fq.scenarios.two_link("none").replace(arm_controller=law, name="coupled", t_end=1.0)
    arm = arm.set("joints.2.quantizer", None).set("joints.1.dead_zone.l1", 0.05)
    return arm.set("joints.2.initial", fq.PolynomialState(alpha=(0.0, 0.0, 4e-3)))


def test_an_arm_file_reads_back_the_same_arm(tmp_path):
    arm = coupled()
    path = tmp_path / "arm.toml"
    arm.save(path)
    text = path.read_text()
    assert text.startswith("# flexquant two-link arm") and "schema_version = 1" in text
    assert "# Elbow mass" in text and "[[joints]]" in text and "[arm_controller]" in text
    back = fq.TwoLinkScenario.load(path)
    assert back == arm
    assert fq.scenarios.load(path) == arm
    a, b = arm.simulate(), back.simulate()
    assert (a.theta_2 == b.theta_2).all() and (a.z == b.z).all()


def test_a_bad_arm_file_is_named(tmp_path):
    path = tmp_path / "arm.toml"
    coupled().save(path)
    text = path.read_text()
    path.write_text(text.replace("schema_version = 1", "schema_version = 99"))
    with pytest.raises(InvalidParameterError) as e:
        fq.TwoLinkScenario.load(path)
    assert e.value.name == "schema_version"
    path.write_text(text.replace("elbow_mass = 1.0", "elbow_mas = 1.0"))
    with pytest.raises(InvalidParameterError) as e:
        fq.TwoLinkScenario.load(path)
    assert e.value.name == "elbow_mas"
    path.write_text("")
    with pytest.raises(ConfigFileError):
        fq.TwoLinkScenario.load(path)
    law = fq.PythonController(lambda m: 0.0)
    with pytest.raises(InvalidParameterError, match="file"):
        coupled().set("joints.1.controller", law).replace(arm_controller=None).save(path)


def test_a_sweep_file_names_an_arm_file_or_holds_its_table(tmp_path):
    arm = coupled()
    arm.save(tmp_path / "arm.toml")
    (tmp_path / "sweep.toml").write_text(
        'scenario = "arm.toml"\n[space]\n"arm_controller.params.ki" = [0.0, 0.2]\n'
    )
    spec = SweepSpec.load(tmp_path / "sweep.toml")
    assert spec.scenario == arm
    df = spec.run(progress=False)
    one = arm.set("arm_controller.params.ki", 0.2).simulate()
    ref = fq.metrics.step_metrics(one.t, one.theta_2, one.tip_2, arm.joints[1].theta_d)
    assert df["overshoot_pct_2"][1] == ref["overshoot_pct"]
    table = SweepSpec.from_dict({"scenario": arm.to_dict(), "space": {"elbow_mass": [1.0]}})
    assert table.scenario == arm


def test_the_command_runs_an_arm_file(tmp_path, capsys):
    arm = coupled()
    arm.save(tmp_path / "arm.toml")
    out = tmp_path / "out"
    assert main(["two-link", "--scenario", str(tmp_path / "arm.toml"), "--out", str(out),
                 "--quiet"]) == 0  # fmt: skip
    assert "coupled" in capsys.readouterr().out
    with open(out / "two_link.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    res = arm.simulate()
    want = (res.theta_2[-1] - arm.joints[1].theta_d) * 180 / 3.141592653589793
    assert [r["method"] for r in rows] == ["coupled"]
    assert float(rows[0]["error_2_deg"]) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize(
    ("command", "file", "needle"),
    [
        (["simulate"], "arm", "is the two-link arm: run it with `flexquant two-link --scenario"),
        (["two-link", "--out", "o", "--scenario"], "single", "is a single link"),
        (["two-link", "--out", "o", "--methods", "pid", "--scenario"], "arm", "not both"),
    ],
)
def test_a_file_of_the_other_model_is_one_line(tmp_path, command, file, needle):
    coupled().save(tmp_path / "arm.toml")
    fq.scenarios.paper("pid").save(tmp_path / "single.toml")
    proc = subprocess.run(
        [sys.executable, "-m", "flexquant.cli", *command, str(tmp_path / f"{file}.toml")],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexquant: error: "), proc.stderr
    assert needle in lines[0]
    assert not (tmp_path / "o").exists()


def test_a_table_is_an_arms_by_a_field_only_the_arm_has():
    assert isinstance(fq.scenarios.from_table({"elbow_mass": 1.0}), fq.TwoLinkScenario)
    assert isinstance(fq.scenarios.from_table({"modes": 2}), fq.TwoLinkScenario)
    assert isinstance(fq.scenarios.from_table({"t_end": 1.0}), fq.Scenario)


def test_a_python_law_in_an_arms_file_is_named_where_it_sits(tmp_path):
    law = fq.PythonController(lambda m: 0.0)
    with pytest.raises(InvalidParameterError) as e:
        fq.scenarios.two_link("pid").set("joints.2.controller", law).save(tmp_path / "a.toml")
    assert e.value.name == "joints.2.controller"
