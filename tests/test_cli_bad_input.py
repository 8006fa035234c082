"""Bad input never gives a traceback, a NaN or lost data.

Every case runs ``python -m hsiopt ...`` and must exit with status 2 and exactly one stderr line
that names the problem (no 'Traceback', no 'internal error'). The cases are started together by
one module fixture (a thread pool of subprocesses), so the whole file takes a few seconds.
"""

from __future__ import annotations

import concurrent.futures
import copy
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = json.loads((ROOT / "examples" / "scenario_small.json").read_text())
PROBLEM = json.loads((ROOT / "examples" / "dslqr_3x3.json").read_text())


def _scenario(**changes):
    data = copy.deepcopy(SCENARIO)
    for key, value in changes.items():
        if key.startswith("current_"):
            data["current"][key[len("current_"):]] = value
        else:
            data[key] = value
    return data


def _problem(**changes):
    data = copy.deepcopy(PROBLEM)
    data["N"] = 4
    for key, value in changes.items():
        if key.startswith("mode0_"):
            data["modes"][0][key[len("mode0_"):]] = value
        else:
            data[key] = value
    return data


#: name -> (arguments, a fragment the one stderr line must contain). ``{d}`` is the work folder.
CASES = {
    # negative seeds were numpy ValueErrors ("internal error")
    "simulate-seed": ("simulate --shape {d}/sq.csv --centroid 0,0 --radius 1.5 --steps 5 --seed -1",
                      "--seed: must be >= 0"),
    "demo-seed": ("demo --seed -1", "--seed: must be >= 0"),
    "synth-seed": ("gestures synth {d}/s.csv --seconds 1 --session-seed -1", "--session-seed"),
    "pointer-demo-seed": ("pointer demo --seed -1", "--seed: must be >= 0"),
    # outputs: never overwrite an input, fail before the work when the folder is missing
    "run-out-is-input": ("run {d}/scenario.json --out {d}/scenario.json", "refusing to overwrite"),
    "train-out-is-input": ("gestures train {d}/flat.csv -o {d}/flat.csv", "refusing to overwrite"),
    "formation-out-is-input": ("formation --polygon-file {d}/tri.csv --agents 5 --out {d}/tri.csv",
                               "refusing to overwrite"),
    "run-out-no-folder": ("run {d}/scenario.json --out {d}/nodir/r.json", "does not exist"),
    # huge coordinates: KDTree / rng overflow
    "graph-huge": ("graph {d}/huge.csv --radius 1", "coordinate range"),
    "simulate-huge-shape": ("simulate --shape {d}/huge.csv --centroid 0,0 --radius 1 --steps 5",
                            "coordinate range"),
    # enormous sizes fail fast (MemoryError or hours before)
    "simulate-steps": ("simulate --shape {d}/sq.csv --centroid 0,0 --radius 1.5 "
                       "--steps 1000000000000", "supported maximum"),
    "plan-horizon": ("plan {d}/horizon.json", "horizon must be <= 1000"),
    "plan-steps-per-goal": ("plan {d}/spg.json", "steps_per_goal must be <="),
    "plan-radii": ("plan {d}/radii.json", "more than the supported"),
    "plan-scale-grid": ("plan {d}/grid.json", "scale_grid must be <="),
    "plan-huge-scale": ("plan {d}/scale.json", "current.scale must be at most"),
    "dslqr-horizon": ("dslqr {d}/n_huge.json", "exceeds the supported maximum"),
    "dslqr-brute-count": ("dslqr {d}/n_1e5.json --method brute", "about 10^"),
    "dslqr-deep-json": ("dslqr {d}/deep.json", "nested too deeply"),
    "dslqr-huge-entry": ("dslqr {d}/q_huge.json", "beyond the supported"),
    "dslqr-overflow": ("dslqr {d}/a_big.json --json", "overflows floating point"),
    "stability-alpha": ("stability --positions {d}/sq.csv --radius 1.5 --alpha 1e308",
                        "at most 1e+100"),
    "synth-tiny": ("gestures synth {d}/s.csv --seconds 0.001", "less than one sample"),
    "synth-long": ("gestures synth {d}/s.csv --seconds 1e12", "--seconds: must be <="),
    "record-long": ("myo record --synthetic --seconds 1e308 {d}/rec", "exceeds 86400 s"),
    "pointer-demo-long": ("pointer demo --seconds 1e9", "--seconds: must be <="),
    "pointer-r-arm": ("pointer decode {d}/none.json {d}/none --r-arm 1e308", "--r-arm"),
    "pointer-onset": ("pointer decode {d}/none.json {d}/none --onset 1e308", "--onset"),
    "train-window": ("gestures train {d}/flat.csv -o {d}/m.json --window 1e308",
                     "more than the supported"),
    "train-flat": ("gestures train {d}/flat.csv -o {d}/m.json", "carries no signal"),
}

#: Commands that succeed on odd but valid input: exactly one strict JSON object on stdout.
JSON_CASES = {
    "stability-tiny-tol": "stability --positions {d}/sq.csv --radius 1.5 --tol 1e-300 --json",
}


def _write_inputs(d: Path) -> None:
    (d / "tri.csv").write_text("x,y\n0,0\n4,0\n2,3\n")
    (d / "sq.csv").write_text("x,y\n" + "".join(f"{i},{j}\n" for i in range(4) for j in range(4)))
    (d / "huge.csv").write_text("0,0\n1e308,0\n0,1e308\n")
    (d / "deep.json").write_text("[" * 100_000 + "]" * 100_000)
    (d / "flat.csv").write_text("".join("0,0,0,0,0,0,0,0\n" for _ in range(4000)))
    files = {
        "scenario.json": _scenario(),
        "horizon.json": _scenario(horizon=10**9),
        "spg.json": _scenario(steps_per_goal=10**12),
        "radii.json": _scenario(radii=[1.0 + 0.01 * k for k in range(101)]),
        "grid.json": _scenario(scale_grid=10**9, planner="joint"),
        "scale.json": _scenario(current_scale=1e300),
        "n_huge.json": _problem(N=10**9),
        "n_1e5.json": _problem(N=10**5),
        "q_huge.json": _problem(mode0_Q=[[1e308, 0, 0], [0, 1, 0], [0, 0, 1]]),
        "a_big.json": _problem(mode0_A=[[1e100] * 3] * 3),
    }
    for name, data in files.items():
        (d / name).write_text(json.dumps(data))


def _run(args: str, d: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hsiopt", *args.format(d=d).split()],
                          capture_output=True, text=True, timeout=120, cwd=d)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    d = tmp_path_factory.mktemp("bad_input")
    _write_inputs(d)
    before = {p.name: p.read_bytes() for p in d.iterdir() if p.is_file()}
    jobs = {**{k: v[0] for k, v in CASES.items()}, **JSON_CASES}
    with concurrent.futures.ThreadPoolExecutor(8) as pool:
        futures = {name: pool.submit(_run, args, d) for name, args in jobs.items()}
        out = {name: f.result() for name, f in futures.items()}
    after = {name: (d / name).read_bytes() for name in before}
    return out, before, after


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_input_is_one_line_exit_2(results, name):
    result = results[0][name]
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, (result.returncode, result.stderr[-500:])
    assert len(lines) == 1, result.stderr[-500:]
    assert "Traceback" not in result.stderr and "internal error" not in result.stderr
    assert CASES[name][1] in lines[0], lines[0]
    assert lines[0].startswith("hsiopt "), lines[0]


def test_no_input_file_is_changed(results):
    _, before, after = results
    assert after == before


def _reject_constant(token):
    raise ValueError(f"{token} in JSON output")


@pytest.mark.parametrize("name", sorted(JSON_CASES))
def test_json_output_is_one_strict_object(results, name):
    result = results[0][name]
    assert result.returncode == 0, result.stderr[-500:]
    payload = json.loads(result.stdout, parse_constant=_reject_constant)  # the whole stdout
    assert isinstance(payload, dict)
    assert result.stdout.count("\n") == 1


def test_csv_with_byte_order_mark_keeps_its_first_row(tmp_path):
    from hsiopt.io import read_points_csv

    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf0,0\n1,0\n0,1\n")
    assert read_points_csv(path).tolist() == [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]


def test_csv_first_row_mixing_numbers_and_text_is_an_error_not_a_header(tmp_path):
    from hsiopt.errors import FileFormatError
    from hsiopt.io import read_points_csv

    path = tmp_path / "typo.csv"
    path.write_text("0,abc\n1,0\n0,1\n")
    with pytest.raises(FileFormatError, match="line 1"):
        read_points_csv(path)
    path.write_text("x,y\n1,0\n")  # a real header is still skipped
    assert read_points_csv(path).tolist() == [[1.0, 0.0]]
