"""Runs from Python against the CLI's outputs: every preset's outcome and summary, the
trajectory's columns, the events."""

import csv
import json
import math
import re
import subprocess

import numpy as np
import pytest

import handover

PRESETS = handover.presets()


def test_presets_are_the_tools():
    assert PRESETS[0] == "fig1" and len(PRESETS) == 14


@pytest.mark.parametrize("preset", PRESETS)
def test_summary_equals_summary_json(preset, cli_run):
    result = handover.run(handover.Scenario.preset(preset))
    with open(cli_run(preset) / "summary.json") as f:
        expected = json.load(f)
    got = dict(result.summary)
    for k in ("wall_time_s",):
        got.pop(k)
        expected.pop(k)
    # Written by the tool only: which of its output files could not be written.
    assert expected.pop("failed_outputs") == []
    assert got == expected
    assert result.outcome == expected["outcome"]


def _csv_columns(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.split(" [")[0] for h in rows[0]]
    return header, rows[1:]


def test_trajectory_arrays_equal_the_csv_columns(cli_run):
    result = handover.run(handover.Scenario.preset("fig1"))
    header, rows = _csv_columns(cli_run("fig1") / "trajectory.csv")
    assert sorted(header) == sorted(result.trajectory)
    assert len(rows) == len(result.trajectory["t"]) == 12001
    for j, name in enumerate(header):
        got = result.trajectory[name]
        if name.startswith("contact_mode_"):
            assert list(got) == [r[j] for r in rows], name
            continue
        assert got.dtype == np.float64 and got.ndim == 1, name
        want = np.array([float(r[j]) if r[j] != "" else math.nan for r in rows])
        same = (got == want) | (np.isnan(got) & np.isnan(want))
        assert same.all(), f"{name}: first difference at row {np.argmin(same)}"


def _numbers_as_floats(text):
    return re.sub(
        r"-?\d+(\.\d+)?(e-?\d+)?", lambda m: repr(float(m.group(0))), text
    )


def test_events_equal_the_csv(cli_run):
    result = handover.run(handover.Scenario.preset("weak-giver-initiated"))
    header, rows = _csv_columns(cli_run("weak-giver-initiated") / "events.csv")
    assert len(rows) == len(result.events)
    for row, event in zip(rows, result.events):
        assert float(row[0]) == event["t"]
        assert row[1] == event["kind"]
        # The same words; impulses (impact events) may be written in another shortest form of
        # the same float (`1e-5` / `1e-05`).
        assert _numbers_as_floats(row[2]) == _numbers_as_floats(event["detail"])
        for j, name in enumerate(header[3:], start=3):
            assert float(row[j]) == event[name], name


def test_conversions():
    result = handover.run(handover.Scenario.preset("one-hand"), record_interval=0.01)
    df = result.to_pandas()
    assert len(df) == 501 and df["object_y"].dtype == np.float64
    pl = result.to_polars()
    assert pl.shape == df.shape
    assert np.array_equal(pl["object_y"].to_numpy(), df["object_y"].to_numpy())


def test_scenarios_from_text_dict_and_overrides(tmp_path):
    path = tmp_path / "heavier.toml"
    path.write_text('name = "heavier"\n[object]\nmass = 0.12\n')
    a = handover.Scenario.from_toml(path)
    b = handover.Scenario.from_toml(path.read_text())
    c = handover.Scenario.from_dict({"name": "heavier", "object": {"mass": 0.12}})
    d = handover.Scenario.preset("fig1").with_overrides({"object.mass": 0.12, "name": "heavier"})
    assert a.name == "heavier" and a.to_toml() == b.to_toml() == c.to_toml()
    assert "mass = 0.12" in a.to_toml() and "mass = 0.12" in d.to_toml()
    assert d.name == "heavier" and "mass = 0.08" in handover.Scenario.preset("fig1").to_toml()


def test_sweep_varies_a_key():
    base = handover.Scenario.preset("fig1").with_overrides({"timeline.end": 8.0})
    table = handover.sweep(base, vary={"receiver.load_rate": [0.12, 0.16]}, jobs=2)
    assert list(table["receiver.load_rate"]) == [0.12, 0.16]
    release = table["giver_release_time"]
    single = handover.run(base, record_interval=None)
    assert release[1] == single.summary["giver_release_time"]
    assert table["outcome"][1] == single.outcome == "unsettled"  # 8 s: not at rest yet
    # A slower ramp releases later.
    assert release[0] > release[1]


def test_a_sweep_of_a_recorded_receiver_reads_its_recording():
    base = handover.Scenario.preset("recorded-linear").with_overrides({"timeline.end": 8.0})
    table = handover.sweep(base, vary={"object.mass": [0.07, 0.08]}, jobs=2)
    single = handover.run(base, record_interval=None)
    assert list(table["outcome"]) == ["unsettled", single.outcome]
    assert table["giver_release_time"][1] == single.summary["giver_release_time"]


def test_simulator_advances_in_segments():
    sim = handover.Simulator(handover.Scenario.preset("fig1"))
    sim.advance_to(6.0)
    state = sim.state
    assert state["t"] == 6.0 and state["contact_modes"] == ["rolling"] * 4
    assert state["giver_open"] is False
    sim.advance_to(8.0)
    assert sim.state["giver_open"] is True
    whole = handover.run(handover.Scenario.preset("fig1"))
    # The segments' ends (6 s, 8 s) are ends of integrator steps: the same run within the
    # integrator's tolerance.
    release = sim.result().summary["giver_release_time"]
    assert abs(release - whole.summary["giver_release_time"]) < 1e-9


def test_sweep_rows_equal_the_tools_results_csv(cli, tmp_path):
    (tmp_path / "s.toml").write_text(
        'name = "s"\nbase = { preset = "fig1" }\n[set]\n"timeline.end" = 8.0\n'
        '[[vary]]\nkey = "giver.strategy"\nvalues = ["receiver-initiated", "giver-initiated"]\n'
        '[[vary]]\nkey = "receiver.load_cap"\nvalues = [0.01, 0.1]\n')
    subprocess.run([cli, "sweep", str(tmp_path / "s.toml"), "--out", str(tmp_path / "out"),
                    "--no-plots"], check=True, capture_output=True)
    header, rows = _csv_columns(tmp_path / "out" / "results.csv")
    base = handover.Scenario.preset("fig1").with_overrides({"timeline.end": 8.0})
    table = handover.sweep(base, vary={"giver.strategy": ["receiver-initiated", "giver-initiated"],
                                       "receiver.load_cap": [0.01, 0.1]})
    assert len(rows) == 4
    for j, name in enumerate(header):
        if name not in table:
            continue  # the sweep's hash of its samples
        for row, got in zip(rows, table[name]):
            if isinstance(got, str) or name in ("giver.strategy",):
                assert row[j] == str(got), name
            elif row[j] == "":
                assert math.isnan(got), name
            else:
                assert float(row[j]) == got, name
