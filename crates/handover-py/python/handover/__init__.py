"""Exact simulation and control of object hand-overs between dual-fingered robot hands.

>>> import handover
>>> result = handover.run(handover.Scenario.preset("fig1"))
>>> result.outcome
'handed_over'

Scenarios are the tool's: presets, TOML files or text, dicts, with the same dotted-key
overrides and messages as ``handover run --set KEY=VALUE``. Simulations run in Rust with the
GIL released; a policy of one's own (``Simulator(scenario, receiver=policy)``) is called at its
control period with what its hand senses and returns what it sets.
"""

from __future__ import annotations

import itertools
import json
import math
import os
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Union

import numpy as np

from . import _core

__all__ = ["Scenario", "Result", "Simulator", "run", "sweep", "presets"]


def presets() -> List[str]:
    """The names of the embedded presets."""
    return list(_core.preset_names())


def _toml_value(value: Any, key: str) -> str:
    """A Python value as the TOML text of ``--set KEY=VALUE``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_toml_value(v, key) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{ " + ", ".join(
            f"{json.dumps(str(k))} = {_toml_value(v, key)}" for k, v in value.items()
        ) + " }"
    raise TypeError(f"{key}: cannot write a {type(value).__name__} as a scenario value")


def _dict_to_toml(d: Mapping[str, Any], prefix: str = "") -> List[str]:
    """A nested dict as dotted-key overrides, leaf by leaf."""
    out = []
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, Mapping):
            out.extend(_dict_to_toml(v, key))
        else:
            out.append(f"{key}={_toml_value(v, key)}")
    return out


class Scenario:
    """A scenario: a base (a preset, a TOML file or text, or the default Fig. 1) and the
    dotted-key overrides applied after it, validated on creation (``ValueError`` with the same
    message as the CLI's)."""

    def __init__(self, kind: str = "default", name: str = "", text: str = "",
                 sets: Iterable[str] = ()):
        self._kind, self._name, self._text = kind, name, text
        self._sets = list(sets)
        self._toml = _core.check(self._kind, self._name, self._text, self._sets)

    @classmethod
    def preset(cls, name: str) -> "Scenario":
        """An embedded preset (``fig1``, ``weak-proposed``, ...)."""
        return cls("preset", name, _core.preset_text(name))

    @classmethod
    def from_toml(cls, path_or_text: Union[str, os.PathLike]) -> "Scenario":
        """A scenario file (a path that exists) or TOML text."""
        p = os.fspath(path_or_text)
        if "\n" not in p and "=" not in p and os.path.isfile(p):
            with open(p, encoding="utf-8") as f:
                return cls("file", p, f.read())
        return cls("file", "<text>", p)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Scenario":
        """A scenario from a (nested) dict of keys, as a file would give them."""
        return cls("default", "", "", _dict_to_toml(d))

    @classmethod
    def default(cls) -> "Scenario":
        """The paper's Fig. 1."""
        return cls()

    def with_overrides(self, overrides: Mapping[str, Any]) -> "Scenario":
        """A copy with dotted-key overrides (``{"object.mass": 0.12}``), as ``--set``."""
        sets = [f"{k}={_toml_value(v, k)}" for k, v in overrides.items()]
        return Scenario(self._kind, self._name, self._text, self._sets + sets)

    def to_toml(self) -> str:
        """The whole scenario, every key with its value, as TOML."""
        return self._toml

    @property
    def name(self) -> str:
        """The scenario's name."""
        for line in self._toml.splitlines():
            if line.startswith("name = "):
                return json.loads(line[len("name = "):])
        return ""

    def __repr__(self) -> str:
        base = {"preset": f"preset {self._name!r}", "file": f"file {self._name!r}"}.get(
            self._kind, "default")
        return f"Scenario({base}, overrides={self._sets!r})"

    def _args(self):
        return self._kind, self._name, self._text, self._sets


class Result:
    """The result of a run: ``outcome``, ``summary`` (summary.json's keys and values),
    ``events`` (a list of dicts) and ``trajectory`` (column name -> 1-D float64 array, NaN
    where the CSV leaves a field empty; ``contact_mode_i`` are string arrays)."""

    def __init__(self, parts: Dict[str, Any]):
        self.summary: Dict[str, Any] = json.loads(parts["summary_json"])
        self.outcome: Optional[str] = parts["outcome"]
        self.events: List[Dict[str, Any]] = list(parts["events"])
        cols = parts["columns"]
        self.trajectory: Dict[str, np.ndarray] = {
            k: (np.asarray(v, dtype=str) if k.startswith("contact_mode_") else v)
            for k, v in cols.items()
        }

    def __repr__(self) -> str:
        n = len(self.trajectory.get("t", ()))
        return f"Result(outcome={self.outcome!r}, rows={n}, events={len(self.events)})"

    def to_pandas(self):
        """The trajectory as a pandas DataFrame."""
        import pandas as pd

        return pd.DataFrame(self.trajectory)

    def to_polars(self):
        """The trajectory as a polars DataFrame."""
        import polars as pl

        return pl.DataFrame(self.trajectory)


class Simulator:
    """A simulation advanced step by step from Python, with policies of one's own.

    ``receiver`` / ``giver``: an object with ``update(obs) -> dict | None`` (or a plain
    callable) and optionally ``control_period`` [s] (default 0.001). ``obs`` has ``time``,
    ``hand``, ``grasping``, ``joint_angles``, ``joint_rates``, ``tip_positions``,
    ``tip_velocities``, ``grip_force``, ``load``, ``mass_estimate``, ``tangential_estimates``.
    The command's keys (all optional): ``grip_force`` (constant f_d), or ``grip_slope`` and
    ``grip_offset`` (f_d = slope m + offset, followed continuously); ``load`` (constant m) or
    ``load_rate`` and ``load_cap`` (a ramp from the present value); ``estimator``
    (``"start"``, with ``estimate`` or the present load, or ``"hold"``); ``open``; ``phase``
    (logged; the receiver's ``"estimating"`` is its cue time); ``next_update`` (the next control
    instant, instead of now + control_period).
    """

    def __init__(self, scenario: Scenario, receiver=None, giver=None,
                 record_interval: Optional[float] = None):
        sets = list(scenario._sets)
        if record_interval is not None:
            sets.append(f"simulation.record_interval={_toml_value(record_interval, 'record_interval')}")
        self._sim = _core.Sim(scenario._kind, scenario._name, scenario._text, sets,
                              receiver, giver)

    def advance_to(self, t: float) -> None:
        """Runs on to time ``t`` [s] (the GIL released)."""
        self._sim.advance_to(float(t))

    @property
    def time(self) -> float:
        return self._sim.time

    @property
    def state(self) -> Dict[str, Any]:
        """The current state (time, coordinates, contact modes, set points, estimates)."""
        return self._sim.state()

    def result(self) -> Result:
        """Runs to the end and returns the :class:`Result`."""
        return Result(self._sim.result())


def run(scenario: Scenario, record_interval: Optional[float] = 0.001) -> Result:
    """Runs a scenario to its end with the GIL released."""
    return Simulator(scenario, record_interval=record_interval).result()


def sweep(scenario: Scenario, vary: Mapping[str, Iterable[Any]], jobs: Optional[int] = None
          ) -> Dict[str, np.ndarray]:
    """Runs the grid of ``vary``'s values (key -> values, the first key slowest) over ``jobs``
    threads (None: every core), the GIL released, each run unrecorded; returns the columns of
    ``handover sweep``'s results.csv (names without units) as arrays: ``sample``, the varied
    keys, ``outcome`` (``"error"`` for a run that could not start or failed), ``error``,
    ``giver_release_time``, ``receiver_cue_time``, ``settle_time``, ``giver_mass_estimate``,
    ``receiver_mass_estimate``, ``max_force_angle_1..4`` [deg], ``max_constraint_violation``,
    ``steps``, ``end_time`` (NaN where results.csv leaves a field empty)."""
    keys = list(vary)
    combos = list(itertools.product(*[list(vary[k]) for k in keys]))
    sets_list = [
        list(scenario._sets) + [f"{k}={_toml_value(v, k)}" for k, v in zip(keys, combo)]
        for combo in combos
    ]
    runs = _core.sweep_runs(scenario._kind, scenario._name, scenario._text, sets_list, jobs)
    numbers = ["giver_release_time", "receiver_cue_time", "settle_time", "giver_mass_estimate",
               "receiver_mass_estimate", "max_force_angle_1", "max_force_angle_2",
               "max_force_angle_3", "max_force_angle_4", "max_constraint_violation", "steps",
               "end_time"]
    rows: Dict[str, List[Any]] = {n: [] for n in ["outcome", "error"] + numbers}
    for text, error in runs:
        rows["error"].append(error)
        if text is None:
            rows["outcome"].append("error")
            for n in numbers:
                rows[n].append(None)
            continue
        s = json.loads(text)
        rows["outcome"].append(s["outcome"] or "error")
        fin = s["final"]
        values = [s["giver_release_time"], s["receiver_cue_time"], s["settle_time"],
                  fin["giver_mass_estimate"], fin["receiver_mass_estimate"],
                  *s["max_force_angle_deg"], s["max_constraint_violation"], s["steps"],
                  s["end_time"]]
        for n, v in zip(numbers, values):
            rows[n].append(v)

    def column(values):
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            return np.array(values, dtype=float)
        return np.array(values)

    out: Dict[str, np.ndarray] = {"sample": np.arange(len(combos))}
    for i, k in enumerate(keys):
        out[k] = column([c[i] for c in combos])
    out["outcome"] = np.array(rows["outcome"], dtype=str)
    out["error"] = np.array(rows["error"], dtype=str)
    for n in numbers:
        out[n] = np.array([np.nan if v is None else v for v in rows[n]], dtype=float)
    return out
