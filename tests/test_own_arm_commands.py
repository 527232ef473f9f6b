"""`anic compare` and `anic montecarlo` on an arm of one's own (issue 11, point 6): the paper's arm
written as a URDF, against a wall turned to the normal +y, with the perturbations a URDF arm adds
(``plant.actual.mass_scale[i]``, ``plant.actual.payload``, ``environment.normal[i]``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("pinocchio", reason="pin (Pinocchio) not installed (pip install -e '.[test]')")

from anic.cli import main  # noqa: E402
from test_own_arm import paper_arm_keys  # noqa: E402

pytestmark = pytest.mark.slow


def _scenario(tmp_path):
    keys = paper_arm_keys(tmp_path)
    lines = [
        'base = "case1"',
        "[simulation]",
        "duration = 1.0",
        "[robot]",
        f'urdf = "{keys["robot.urdf"]}"',
        'end_effector = "tip"',
        'task_axes = ["x", "y"]',
        "gravity = [0.0, -9.81, 0.0]",
        "[plant.actual]",
        "mass_scale = [1.2, 1.1]",
        "[environment]",
        "normal = [0.0, 1.0]",
        "x_e = 1.45",
        "[montecarlo]",
        'perturb = ["plant.actual.mass_scale[1]*=uniform(-0.2, 0.2)", "plant.actual.payload=uniform(0.0, 0.5)", '
        '"environment.normal[0]+=uniform(-0.05, 0.05)"]',
    ]
    path = tmp_path / "own.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_compare_on_an_own_arm_runs_every_selected_controller(tmp_path):
    path = _scenario(tmp_path)
    out = tmp_path / "cmp"
    assert main(["compare", str(path), "--only", "anic,impedance_ct,hybrid_pi", "--no-figures", "--out", str(out)]) == 0
    rows = {}
    for name in ("anic", "impedance_ct", "hybrid_pi"):
        m = json.loads((out / name / "metrics.json").read_text())
        rows[name] = m
        assert not m["diverged"], name
        assert m["peak_contact_force_N"] > 10.0, name  # every controller meets the turned wall
    assert rows["anic"]["rms_force_err_contact_N"] != rows["impedance_ct"]["rms_force_err_contact_N"]


def test_montecarlo_on_an_own_arm_draws_its_arm_sized_keys(tmp_path):
    path = _scenario(tmp_path)
    out = tmp_path / "mc"
    assert main(["montecarlo", str(path), "--runs", "3", "--no-figures", "--devices", "1", "--out", str(out)]) == 0
    import pyarrow.parquet as pq

    t = pq.read_table(out / "runs.parquet").to_pydict()
    assert t["status"] == ["ok"] * 3
    for col, lo, hi in (
        ("plant.actual.mass_scale[1]", 1.1 * 0.8, 1.1 * 1.2),
        ("plant.actual.payload", 0.0, 0.5),
        ("environment.normal[0]", -0.05, 0.05),
    ):
        v = np.asarray(t[col])
        assert np.all((v >= lo) & (v <= hi)) and len(set(v)) == 3, col
    assert all(p == p for p in t["peak_contact_force_N"])  # every run touched the wall


def test_a_study_whose_draws_are_all_invalid_stops_before_it_starts(tmp_path, capsys):
    """A URDF scenario on ``base = "case1"`` inherits case1's two-link perturbation set
    (``plant.actual.m1*=...``), which does not apply to a URDF arm: every draw is invalid. ``anic
    montecarlo`` and ``anic tune`` stop before writing anything, exit 2, naming the key and the fix
    (0.5 wrote a study of invalid rows with exit 0, and tuned for 1403 generations)."""
    keys = paper_arm_keys(tmp_path)
    path = tmp_path / "inherits.toml"
    path.write_text(
        "\n".join(
            [
                'base = "case1"',
                "[simulation]",
                "duration = 1.0",
                "[robot]",
                f'urdf = "{keys["robot.urdf"]}"',
                'end_effector = "tip"',
                'task_axes = ["x", "y"]',
                "gravity = [0.0, -9.81, 0.0]",
            ]
        )
        + "\n"
    )
    for argv, out in (
        (["montecarlo", str(path), "--runs", "4", "--devices", "1"], tmp_path / "mc"),
        (["tune", str(path), "--generations", "1", "--population", "2", "--draws", "2", "--devices", "1"], tmp_path / "tu"),
    ):
        rc = main([*argv, "--out", str(out)])
        err = capsys.readouterr().err
        assert rc == 2, err
        line = err.strip().splitlines()[-1]
        assert "`plant.actual.m1`" in line and "every one of the" in line and "fix the perturbation set" in line, err
        assert not out.exists()


def test_without_pinocchio_a_urdf_scenario_is_one_line_naming_the_extra(monkeypatch, capsys, tmp_path):
    """`anic run puma3` on a machine without Pinocchio: one line that names anic[urdf], exit 2 (0.5 printed a
    33-line traceback advising `pip install pin`)."""
    import sys

    from anic.scenario import arm

    arm._chain.cache_clear()
    monkeypatch.setitem(sys.modules, "pinocchio", None)  # `import pinocchio` raises ImportError
    try:
        rc = main(["run", "puma3", "--out", str(tmp_path / "o")])
    finally:
        arm._chain.cache_clear()
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "anic[urdf]" in err[0] and "`robot.urdf`" in err[0], err
    assert not (tmp_path / "o").exists()


def test_a_bad_perturbation_index_writes_nothing(tmp_path, capsys):
    """`--perturb` with an element index beyond the arm's joints: exit 2 before anything is written, so the
    corrected rerun into the same --out is not refused as "a different study" (issue 20)."""
    out = tmp_path / "mc"
    rc = main(["montecarlo", "puma3", "--runs", "2", "--devices", "1", "--out", str(out), "--perturb", "initial.q[7]+=uniform(0, 0.01)"])
    err = capsys.readouterr().err
    assert rc == 2 and "out of range" in err and not out.exists(), err
