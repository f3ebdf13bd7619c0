"""Errors cross the boundary as clear Python exceptions with the CLI's messages."""

import subprocess
import traceback

import pytest

import handover


def test_a_key_typo_is_a_value_error_with_the_cli_message(cli):
    with pytest.raises(ValueError) as e:
        handover.Scenario.preset("fig1").with_overrides({"object.mas": 0.1})
    cli_message = subprocess.run(
        [cli, "check", "--preset", "fig1", "--set", "object.mas=0.1"],
        capture_output=True, text=True)
    assert cli_message.returncode == 2
    assert str(e.value) in cli_message.stderr
    assert "object.mass" in str(e.value)


def test_an_out_of_range_value_is_a_value_error_naming_the_key():
    with pytest.raises(ValueError, match=r"--set contact.mu=-0.5: contact.mu = -0.5"):
        handover.Scenario.preset("fig1").with_overrides({"contact.mu": -0.5})
    with pytest.raises(ValueError, match="unknown preset `fig2`"):
        handover.Scenario.preset("fig2")


class Raising:
    control_period = 0.01

    def update(self, obs):
        if obs["time"] > 6.0:
            raise ZeroDivisionError("policy gave up")
        return None


def test_a_policy_that_raises_stops_the_run_and_is_re_raised_with_its_traceback():
    sim = handover.Simulator(handover.Scenario.preset("fig1"), receiver=Raising())
    with pytest.raises(ZeroDivisionError, match="policy gave up") as e:
        sim.advance_to(12.0)
    frames = [f.name for f in traceback.extract_tb(e.value.__traceback__)]
    assert "update" in frames
    assert 6.0 < sim.time < 6.02


def test_a_wrong_return_type_is_a_type_error():
    sim = handover.Simulator(handover.Scenario.preset("fig1"), receiver=lambda obs: 3.5)
    with pytest.raises(TypeError, match=r"receiver policy returned 3.5 \(float\): expected a dict"):
        sim.advance_to(12.0)
    sim = handover.Simulator(handover.Scenario.preset("fig1"),
                             receiver=lambda obs: {"grip": 1.0})
    with pytest.raises(TypeError, match="unknown key `grip`"):
        sim.advance_to(12.0)
    sim = handover.Simulator(handover.Scenario.preset("fig1"),
                             receiver=lambda obs: {"grip_force": "strong"})
    with pytest.raises(TypeError, match="grip_force = 'strong': expected a number"):
        sim.advance_to(12.0)


def test_a_non_finite_command_is_an_error_naming_it():
    sim = handover.Simulator(handover.Scenario.preset("fig1"),
                             receiver=lambda obs: {"grip_force": float("nan")})
    with pytest.raises(RuntimeError, match="grip_force = NaN"):
        sim.advance_to(12.0)


def test_a_failed_simulation_raises_the_tools_exit_3_message(cli, tmp_path):
    scenario = handover.Scenario.preset("fig1").with_overrides(
        {"simulation.violation_limit": 1e-18})
    with pytest.raises(RuntimeError) as e:
        handover.run(scenario)
    tool = subprocess.run(
        [cli, "run", "--preset", "fig1", "--no-plots", "--no-report", "--out", str(tmp_path),
         "--set", "simulation.violation_limit=1e-18"], capture_output=True, text=True)
    assert tool.returncode == 3
    assert str(e.value).startswith("the simulation failed: the simulation diverged at t = ")
    assert f"error: {e.value}; the outputs recorded up to then are in" in tool.stderr


def test_what_a_failed_run_recorded_stays_readable():
    sim = handover.Simulator(handover.Scenario.preset("fig1"), receiver=Raising())
    with pytest.raises(ZeroDivisionError):
        sim.advance_to(12.0)
    result = sim.result()
    assert result.summary["termination"] == "failed"
    assert result.summary["error"].endswith(
        "the receiver's policy failed: ZeroDivisionError: policy gave up")
    t = result.trajectory["t"]
    assert 5.99 < t[-1] <= sim.time < 6.02
