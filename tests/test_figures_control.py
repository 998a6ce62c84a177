"""Smoke test of Figures 9-10, the control, limits and friction studies (quick mode: 1 s runs in
CasADi's virtual machine): the files are written, and their key numbers have the properties the
figures claim (the full-length limit results are measured in tests/test_limits.py and
tests/test_mujoco.py)."""

from __future__ import annotations

import csv
import json

import pytest

from symse3.figures import run


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("figures_control")
    names = ("fig09_workspace_feedback", "fig10_ff_pd", "study_control", "study_limits",
             "study_friction")
    return {name: run(name, out, quick=True, quiet=True) for name in names}


def _numbers(paths) -> dict:
    (path,) = [p for p in paths if p.suffix == ".json"]
    return json.loads(path.read_text())


def test_files_are_written(outputs):
    for name, paths in outputs.items():
        suffixes = sorted(p.suffix for p in paths)
        assert {".png", ".pdf", ".json"} <= set(suffixes), name
        assert all(p.exists() and p.stat().st_size > 0 for p in paths), name
    assert any(p.suffix == ".csv" for p in outputs["study_control"])


def test_fig09_error_converges_and_the_transport_is_needed(outputs):
    """gamma_e rebuilt from gamma_e(0) with X_e = X - Ad(gamma_e^-1) X_r (eq. 16) retraces the
    measured error; without the transport (X - X_r) it goes astray."""
    n = _numbers(outputs["fig09_workspace_feedback"])
    key = "fig09_workspace_feedback_"
    assert n[key + "initial_error_deg"] > 30 and n[key + "initial_error_mm"] > 100
    assert n[key + "final_error_mm"] < 0.3 * n[key + "initial_error_mm"]
    assert n[key + "final_error_deg"] < 0.3 * n[key + "initial_error_deg"]
    assert n[key + "rebuild_with_transport_max_distance"] < 1e-5
    assert n[key + "rebuild_without_transport_max_distance"] > 1e-2


def test_fig10_weights_move_the_correction_off_the_base_only(outputs):
    """Same gains, base weighted x100: the end-effector error is unchanged (dynamic pull-back),
    the base's deviation caused by the feedback and its peak acceleration shrink."""
    n = {k.removeprefix("fig10_ff_pd_"): v for k, v in _numbers(outputs["fig10_ff_pd"]).items()}
    assert n["ee_error_difference_high_vs_heavy_base_mm"] < 0.01
    assert (n["high_max_base_deviation_from_zero_error_mm"]
            > 3 * n["high_heavy_base_max_base_deviation_from_zero_error_mm"])
    assert n["high_peak_base_acceleration"] > 3 * n["high_peak_base_acceleration_zero_error"]
    assert n["high_heavy_base_peak_base_acceleration"] < n["high_peak_base_acceleration"]
    # lower gains: a smaller PD wrench and a slower recovery
    assert n["tuned_heavy_base_peak_f_pd_trans"] < n["high_peak_f_pd_trans"]
    assert n["tuned_heavy_base_error_at_0.5s_mm"] > n["high_error_at_0.5s_mm"]


def test_study_drift_degrades_the_joint_controller_only(outputs):
    paths = {p.name: p for p in outputs["study_control"]}
    with paths["study_control.csv"].open() as fh:
        rows = list(csv.DictReader(fh))
    with paths["study_control_summary.csv"].open() as fh:
        assert len(list(csv.DictReader(fh))) == 4  # one per disturbance
    assert len(rows) == 1 * 2 * 4 * 3  # quick: 1 reference x starts x disturbances x controllers
    final = {(r["start"], r["disturbance"], r["controller"]): float(r["final_translation_mm"])
             for r in rows}
    # from the reference's start (from the initial error, 1 s is still the recovery)
    joint = final[("on_reference", "drift", "joint")]
    assert joint > 10 * final[("on_reference", "drift", "workspace-dynamic")]
    assert joint > 10 * final[("on_reference", "none", "joint")]
    assert final[("initial_error", "drift", "joint")] > final[("initial_error", "none", "joint")]
    for r in rows:
        assert 0 < float(r["sim_wall_s"]) <= float(r["run_wall_s"])  # the run includes the sim
        assert float(r["peak_arm_torque_minus_gravity_Nm"]) > 0
    assert _numbers(outputs["study_control"])["study_control: runs"] == len(rows)


def test_study_limits_saturates_and_agrees_with_mujoco(outputs):
    """Quick mode (the first second: the stiff gains' recovery, before the wrist reaches its
    limit): the limit handling clips the command to the effort limits, the ideal controller's
    command exceeds them, and MuJoCo's closed loops equal ours."""
    pytest.importorskip("mujoco")
    n = {k.removeprefix("study_limits: "): v for k, v in _numbers(outputs["study_limits"]).items()}
    peak = "symse3: peak torque / effort limit (commanded)"
    assert n[f"handled, {peak}"] == pytest.approx(1.0, abs=1e-12)
    assert n[f"stops, {peak}"] > 2
    for key in ("stops", "handled"):
        assert n[f"{key}: end-effector pose, ours vs MuJoCo, max difference [m, rad]"] < 1e-9
    assert n[f"damped, {peak}"] < 1


def test_study_friction_compensation_recovers_the_frictionless_tracking(outputs):
    """After 1 s from the initial error (quick), the uncompensated runs are further off than
    the frictionless ones by far, the compensated ones close to them."""
    n = _numbers(outputs["study_friction"])
    for controller in ("workspace-dynamic", "joint"):
        final = {p: n[f"study_friction: {controller}, {p}: final translation error [mm]"]
                 for p in ("frictionless", "uncompensated", "compensated")}
        assert final["uncompensated"] > 5 * final["frictionless"]
        assert abs(final["compensated"] - final["frictionless"]) < 0.1 * final["frictionless"]
