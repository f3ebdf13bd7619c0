#!/usr/bin/env python3
"""Checks that polars, pandas and numpy read the CSV outputs of `handover` as they are meant.

For the default run's trajectory.csv and events.csv (the directory given by --run) and for the
results.csv of a small sweep (run here with --binary), each reader must:

- type every numeric column as float64 (int64 for the integer columns `sample`, `events` and `steps`),
  and every text column as text;
- read every value back to the bits that the file's text denotes (Python's float(), which
  rounds correctly) and every empty field as missing;

and the values must be the ones the binary computed, checked against summary.json (written by
a different float formatter): the last trajectory row's time is `end_time`, the events' phase
times are the summary's times, and a sweep row equals the summary of `handover run` with the same overrides.

polars types a column from its first 100 rows by default (`infer_schema_length=100`); a column
that is empty in all of them (the receiver's quantities before its contact at t_0) comes out
as text. Those columns are listed; with `infer_schema_length=None` every column must be typed
right. Exit status 0 when every check holds, 1 otherwise.

Usage: check_readers.py --binary target/release/handover --run handover-out/fig1
"""

import argparse
import csv
import json
import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import polars as pl

# Columns that hold text; every other column is numeric.
TEXT_PREFIXES = ("contact_mode_", "kind", "detail", "outcome", "error", "sweep_hash")
# Columns that hold whole numbers.
INTEGER_COLUMNS = ("sample", "events", "steps")

# The small sweep (shared with the Rust tests) and its sample compared with a run.
SWEEP = Path(__file__).resolve().parent.parent / "crates/handover-cli/tests/data/readers-sweep.toml"
# The sample of SWEEP whose row is compared with a run of the same overrides.
SWEEP_SAMPLE = 3
SWEEP_SAMPLE_SETS = ["timeline.end=9.0", "object.mass=0.08", "receiver.load_cap=0.2"]

failures = []
checks = 0


def check(condition, message):
    """Records a failed check (and goes on, so that one run lists them all)."""
    global checks
    checks += 1
    if not condition:
        failures.append(message)
        print(f"  FAIL {message}")
    return condition


def attempt(what, read):
    """Calls a reader; a reader that raises is a failed check, and None."""
    try:
        return read()
    except Exception as e:  # noqa: BLE001 - any reader error is the finding
        check(False, f"{what} failed: {type(e).__name__}: {str(e).splitlines()[0]}")
        return None


def kind_of(column):
    if column.startswith(TEXT_PREFIXES):
        return "text"
    if column in INTEGER_COLUMNS:
        return "int"
    return "float"


def read_text(path):
    """The header and rows of a CSV file as text, by Python's csv module."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def expected(rows, k, kind):
    """Column k as the text denotes it: float64 with NaN where empty, or int64."""
    if kind == "int":
        return np.array([int(r[k]) for r in rows], dtype=np.int64)
    return np.array([float(r[k]) if r[k] != "" else math.nan for r in rows], dtype=np.float64)


def same_values(got, want, kind):
    got = np.asarray(got)
    if kind == "int":
        return got.dtype == np.int64 and np.array_equal(got, want)
    got = got.astype(np.float64)
    missing = np.isnan(want)
    return bool(
        np.array_equal(np.isnan(got), missing)
        and np.array_equal(bits(got[~missing]), bits(want[~missing]))
    )


def check_file(name, path, numpy_reader):
    """Checks every reader on one file; returns the text rows for the cross-checks."""
    header, rows = read_text(path)
    print(f"{name}: {len(rows)} rows, {len(header)} columns ({path})")
    kinds = [kind_of(c) for c in header]

    for k, column in enumerate(header):
        if kinds[k] == "float":
            integral = [r[k] for r in rows if r[k] and "." not in r[k] and "e" not in r[k]]
            check(
                not integral,
                f"{name}: {column}: {len(integral)} fields such as {integral[:1]} have neither a decimal point nor an exponent",
            )

    # polars, as a user calls it, then with the whole file for its type inference.
    default = attempt(f"{name}: polars read_csv()", lambda: pl.read_csv(path))
    if default is not None:
        check_polars_default(name, header, rows, kinds, default)
    full = attempt(f"{name}: polars read_csv(infer_schema_length=None)",
                   lambda: pl.read_csv(path, infer_schema_length=None))
    if full is not None:
        check_polars_full(name, header, rows, kinds, full)
    frame = attempt(f"{name}: pandas read_csv()", lambda: pd.read_csv(path))
    if frame is not None:
        check_pandas(name, header, rows, kinds, frame)
    check_numpy(name, path, header, rows, kinds, numpy_reader)
    return header, rows


def counts(kinds):
    return sum(k == "float" for k in kinds), sum(k == "int" for k in kinds), sum(k == "text" for k in kinds)


def check_polars_default(name, header, rows, kinds, default):
    window = min(100, len(rows))
    text_by_window = []
    for k, column in enumerate(header):
        dtype = default.schema[column]
        if kinds[k] == "float" and dtype == pl.String:
            empty_in_window = all(r[k] == "" for r in rows[:window])
            if check(
                empty_in_window,
                f"{name}: polars default: {column} is {dtype} though it has values in its first {window} rows",
            ):
                text_by_window.append(column)
    print(
        f"  polars read_csv(): every numeric column with a value in the first {window} rows typed right; "
        f"{len(text_by_window)} empty in all of them come out as text"
        + (f" ({', '.join(text_by_window)})" if text_by_window else "")
    )


def check_polars_full(name, header, rows, kinds, full):
    floats, ints, texts = counts(kinds)
    for k, column in enumerate(header):
        dtype = full.schema[column]
        want = {"float": pl.Float64, "int": pl.Int64, "text": pl.String}[kinds[k]]
        if kinds[k] == "text" and dtype == pl.String:
            continue
        if kinds[k] == "text" and all(r[k] == "" for r in rows):
            continue  # an all-empty text column (no sweep error): nothing to type
        if check(dtype == want, f"{name}: polars: {column} is {dtype}, expected {want}"):
            if kinds[k] != "text":
                check(
                    same_values(full[column].fill_null(math.nan).to_numpy()
                                if kinds[k] == "float" else full[column].to_numpy(),
                                expected(rows, k, kinds[k]), kinds[k]),
                    f"{name}: polars: {column}: values differ from the file's text",
                )
    print(f"  polars read_csv(infer_schema_length=None): {floats} Float64, {ints} Int64, {texts} text columns checked")


def check_pandas(name, header, rows, kinds, frame):
    """pandas, as a user calls it."""
    floats, ints, _ = counts(kinds)
    for k, column in enumerate(header):
        dtype = frame[column].dtype
        if kinds[k] == "text":
            check(
                not pd.api.types.is_numeric_dtype(dtype) or frame[column].isna().all(),
                f"{name}: pandas: text column {column} is {dtype}",
            )
            continue
        want = "float64" if kinds[k] == "float" else "int64"
        if check(str(dtype) == want, f"{name}: pandas: {column} is {dtype}, expected {want}"):
            check(
                same_values(frame[column].to_numpy(), expected(rows, k, kinds[k]), kinds[k]),
                f"{name}: pandas: {column}: values differ from the file's text",
            )
    print(f"  pandas read_csv(): {floats} float64, {ints} int64 columns checked")


def check_numpy(name, path, header, rows, kinds, numpy_reader):
    floats, ints, _ = counts(kinds)
    numeric = [k for k in range(len(header)) if kinds[k] != "text"]
    if numpy_reader == "genfromtxt":
        # dtype=None infers each column's type from its text, as polars and pandas do.
        array = attempt(f"{name}: numpy genfromtxt(dtype=None)", lambda: np.atleast_1d(
            np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")))
        if array is None:
            return
        names = array.dtype.names
        check(len(names) == len(header), f"{name}: numpy: {len(names)} columns, expected {len(header)}")
        for k in numeric:
            column, got = header[k], array[names[k]]
            want = "float64" if kinds[k] == "float" else "int64"
            if check(str(got.dtype) == want, f"{name}: numpy genfromtxt: {column} is {got.dtype}, expected {want}"):
                check(
                    same_values(got, expected(rows, k, kinds[k]), kinds[k]),
                    f"{name}: numpy: {column}: values differ from the file's text",
                )
        print(f"  numpy genfromtxt(dtype=None): {floats} float64, {ints} int64 columns checked")
    else:
        # The detail column quotes commas, which only loadtxt's quotechar handles; every
        # numeric field of events.csv is present, so loadtxt reads them as float64.
        array = attempt(f"{name}: numpy loadtxt()", lambda: np.loadtxt(
            path, delimiter=",", skiprows=1, usecols=numeric, quotechar='"', ndmin=2))
        if array is None:
            return
        check(array.dtype == np.float64, f"{name}: numpy loadtxt: {array.dtype}")
        for j, k in enumerate(numeric):
            check(
                same_values(array[:, j], expected(rows, k, kinds[k]), kinds[k]),
                f"{name}: numpy: {header[k]}: values differ from the file's text",
            )
        print(f"  numpy loadtxt(quotechar='\"'): {len(numeric)} float64 columns checked")


def exact(field, value, what):
    """A field's value against a summary.json number, bit for bit."""
    got = float(field)
    check(
        value is not None and bits([got])[0] == bits([float(value)])[0],
        f"{what}: {field} in the CSV, {value!r} in summary.json",
    )


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--binary", required=True, type=Path, help="the handover binary")
    parser.add_argument("--run", required=True, type=Path, help="output directory of the default run")
    args = parser.parse_args()
    print(f"polars {pl.__version__}, pandas {pd.__version__}, numpy {np.__version__}")

    summary = json.loads((args.run / "summary.json").read_text())
    header, rows = check_file("trajectory.csv", args.run / "trajectory.csv", "genfromtxt")
    column = {c: k for k, c in enumerate(header)}
    exact(rows[-1][column["t [s]"]], summary["end_time"], "trajectory.csv: last t vs end_time")

    header, rows = check_file("events.csv", args.run / "events.csv", "loadtxt")
    for detail, key in [
        ("giver: open", "giver_release_time"),
        ("receiver: touching", "receiver_contact_time"),
        ("giver: following", "transfer_start_time"),
    ]:
        times = [r[0] for r in rows if r[2] == detail]
        if check(times, f"events.csv: no event {detail!r}"):
            exact(times[0], summary[key], f"events.csv: {detail!r} vs {key}")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        subprocess.run(
            [str(args.binary), "sweep", str(SWEEP), "--out", str(tmp / "sweep"), "--no-plots"],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        header, rows = check_file("results.csv", tmp / "sweep" / "results.csv", "genfromtxt")
        args_run = [str(args.binary), "run", "--no-plots", "--out", str(tmp / "run")]
        for s in SWEEP_SAMPLE_SETS:
            args_run += ["--set", s]
        subprocess.run(args_run, check=True, stdout=subprocess.DEVNULL)
        run = json.loads((tmp / "run" / "summary.json").read_text())
        column = {c: k for k, c in enumerate(header)}
        row = rows[SWEEP_SAMPLE]
        check(row[column["outcome"]] == run["outcome"], f"results.csv: outcome {row[column['outcome']]} vs {run['outcome']}")
        check(int(row[column["steps"]]) == run["steps"], "results.csv: steps vs summary.json")
        for name, value in [
            ("giver_release_time [s]", run["giver_release_time"]),
            ("receiver_cue_time [s]", run["receiver_cue_time"]),
            ("receiver_mass_estimate [kg]", run["final"]["receiver_mass_estimate"]),
            ("max_constraint_violation [m]", run["max_constraint_violation"]),
            ("end_time [s]", run["end_time"]),
        ]:
            exact(row[column[name]], value, f"results.csv sample {SWEEP_SAMPLE}: {name}")

    print(f"readers: {checks - len(failures)} passed, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
