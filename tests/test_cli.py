"""The ``pendubot`` command line: files it writes, their contents, and every kind of bad input.

The CLI runs in-process (``main(argv)`` returns the exit status) except for one end-to-end run
of the installed script.  Simulated durations are short (<= 0.5 s, or cheap coarse runs).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import pendubot as pb
from pendubot.cli.main import main
from pendubot.control import CONTROLLERS, SWITCHING, make_controller

HEADER = "t,q1,q2,dq1,dq2,u,tau,y_ref"
SHORT = ["--duration", "0.5", "--dt", "1e-4"]


def run_cli(capsys, *argv):
    """Run the CLI in-process; return (exit status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def read_csv(path: Path) -> tuple[str, np.ndarray]:
    text = path.read_text()
    header = text.splitlines()[0]
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.fixture(scope="module")
def short_ts_run(tmp_path_factory):
    """One in-process ``simulate`` of the TS regulator, 0.5 s at dt = 1e-4 (5000 steps)."""
    out = tmp_path_factory.mktemp("ts_run")
    code = main(["simulate", "--controller", "ts", *SHORT, "--out", str(out)])
    assert code == 0
    plant = pb.Pendubot()
    res = pb.simulate(plant, pb.TSFuzzyRegulator.paper(plant), duration=0.5, dt=1e-4)
    return out, res


# -- simulate: the files and their contents ---------------------------------------------------

def test_trajectory_csv_has_the_documented_header_and_row_count(short_ts_run):
    out, _ = short_ts_run
    header, rows = read_csv(out / "trajectory.csv")
    assert header == HEADER
    assert rows.shape == (round(0.5 / 1e-4 / 1) + 1, 8)
    np.testing.assert_allclose(rows[:, 0], np.arange(rows.shape[0]) * 1e-4, rtol=0, atol=1e-15)
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "trajectory.csv"]


def test_trajectory_csv_round_trips_simulate_in_full_precision(short_ts_run):
    out, res = short_ts_run
    _, rows = read_csv(out / "trajectory.csv")
    # bit-for-bit: %.17g round-trips doubles, so the parsed file equals the in-memory run
    assert np.array_equal(rows, res.table())


def test_trajectory_rows_obey_the_euler_update_with_the_held_torque(short_ts_run):
    out, _ = short_ts_run
    _, rows = read_csv(out / "trajectory.csv")
    plant = pb.Pendubot()
    dt = 1e-4
    x, tau = rows[:, 1:5], rows[:, 6]
    f = np.array([plant.dynamics(x[k], tau[k]) for k in range(len(x) - 1)])
    # x_{k+1} = x_k + dt f(x_k, tau_k): increments are ~1e-3, rounding ~1e-16
    np.testing.assert_allclose(x[1:] - x[:-1], dt * f, rtol=0, atol=1e-12)
    assert np.array_equal(rows[:, 5], rows[:, 6])  # no disturbance: tau = u


def test_trajectory_reference_column_is_the_papers_sine(short_ts_run):
    out, _ = short_ts_run
    _, rows = read_csv(out / "trajectory.csv")
    t = rows[:, 0]
    np.testing.assert_allclose(rows[:, 7], np.sin(2 * math.pi * t / 5), rtol=0, atol=1e-12)


def test_metrics_json_holds_metrics_and_the_whole_configuration(short_ts_run):
    out, res = short_ts_run
    record = json.loads((out / "metrics.json").read_text())
    assert record["status"] == "ok" == res.status
    assert record["diverged_at"] is None
    assert record["metrics"] == json.loads(json.dumps(res.metrics()))
    assert record["config"] == json.loads(json.dumps(res.config))
    assert record["params"] == pb.PendubotParams().to_dict()
    assert record["reference"]["amplitude"] == 1.0
    assert math.isclose(record["reference"]["omega"], 2 * math.pi / 5)
    assert record["controller"]["name"] == "ts"
    assert record["command"].startswith("pendubot simulate --controller ts")
    assert record["trajectory"]["columns"] == HEADER.split(",")
    # the mean |e| metric by its definition, recomputed from the written steps k = 0 .. n-1
    _, rows = read_csv(out / "trajectory.csv")
    e = rows[:-1, 2] - rows[:-1, 7]
    assert math.isclose(record["metrics"]["mean_abs_error"], np.mean(np.abs(e)), rel_tol=1e-12)
    assert math.isclose(record["metrics"]["max_abs_error"], np.max(np.abs(e)), rel_tol=1e-12)


def test_summary_reports_status_errors_q1_range_and_torque(short_ts_run, tmp_path, capsys):
    _, res = short_ts_run
    code, out, err = run_cli(capsys, "simulate", "--controller", "ts", *SHORT, "--out", tmp_path)
    assert code == 0 and err == ""
    m = res.metrics()
    assert "status      ok" in out
    assert f"{m['mean_abs_error']:.6g}" in out and f"{m['max_abs_error']:.6g}" in out
    assert f"[{m['q1_min']:.6g}, {m['q1_max']:.6g}]" in out
    assert f"{m['max_abs_tau']:.6g}" in out
    assert "diverged" not in out


def test_record_every_thins_rows_but_not_metrics(tmp_path, capsys):
    a, b = tmp_path / "all", tmp_path / "thin"
    args = ["simulate", "--controller", "ts", "--duration", "0.2", "--dt", "1e-3"]
    assert run_cli(capsys, *args, "--out", a)[0] == 0
    assert run_cli(capsys, *args, "--record-every", "10", "--out", b)[0] == 0
    _, rows_a = read_csv(a / "trajectory.csv")
    _, rows_b = read_csv(b / "trajectory.csv")
    assert rows_b.shape[0] == round(0.2 / 1e-3 / 10) + 1
    assert np.array_equal(rows_b, rows_a[::10])
    ma = json.loads((a / "metrics.json").read_text())["metrics"]
    mb = json.loads((b / "metrics.json").read_text())["metrics"]
    assert ma == mb


def _params_file(tmp_path: Path) -> Path:
    path = tmp_path / "heavy.toml"
    path.write_text("m2 = 0.4\nI2 = 0.005\n")
    return path


@pytest.mark.parametrize("case", ["rk4-x0", "hanging", "reference", "params", "smc-sat"])
def test_options_reach_plant_design_and_run(case, tmp_path, capsys):
    """Each option changes the run exactly as the same settings passed to simulate()."""
    params = pb.PendubotParams()
    ref = pb.Exosystem.sine()
    name, design_opts, sim_opts = "ts", {}, {}
    extra: list[str] = []
    if case == "rk4-x0":
        extra = ["--method", "rk4", "--x0=1.5,0.05,-0.1,0.2"]
        sim_opts = {"method": "rk4", "x0": [1.5, 0.05, -0.1, 0.2]}
    elif case == "hanging":  # a named state: at rest, both links down (q1 = -pi/2)
        extra = ["--x0", "hanging"]
        sim_opts = {"x0": [-math.pi / 2, 0.0, 0.0, 0.0]}
    elif case == "reference":
        extra = ["--amplitude", "0.5", "--omega", "2.0"]
        ref = pb.Exosystem.sine(0.5, 2.0)
    elif case == "params":
        extra = ["--params", str(_params_file(tmp_path))]
        params = pb.PendubotParams(m2=0.4, I2=0.005)
    else:
        name = "smc"
        extra = ["--switching", "sat", "--phi", "0.1"]
        design_opts = {"switching": "sat", "phi": 0.1}
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "simulate", "--controller", name, "--duration", "0.2",
                           "--dt", "1e-3", *extra, "--out", out)
    assert code == 0, err
    plant = pb.Pendubot(params)
    design = make_controller(name, plant, ref, **design_opts)
    res = pb.simulate(plant, design, duration=0.2, dt=1e-3, **sim_opts)
    _, rows = read_csv(out / "trajectory.csv")
    assert np.array_equal(rows, res.table())
    record = json.loads((out / "metrics.json").read_text())
    assert record["config"] == json.loads(json.dumps(res.config))
    assert record["params"] == params.to_dict()
    assert record["reference"]["S"] == ref.S.tolist()
    for key, value in design_opts.items():
        assert record["controller"]["settings"][key] == value


def test_paper_disturbance_is_added_to_the_torque(tmp_path, capsys):
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "simulate", "--controller", "ts", "--duration", "4.5",
                           "--dt", "1e-3", "--record-every", "5", "--disturbance", "paper",
                           "--out", out)
    assert code == 0, err
    _, rows = read_csv(out / "trajectory.csv")
    d = pb.Disturbance.paper()(rows[:, 0])
    assert np.any(d != 0)
    np.testing.assert_allclose(rows[:, 6] - rows[:, 5], d, rtol=0, atol=1e-12)
    record = json.loads((out / "metrics.json").read_text())
    assert record["config"]["disturbance"] == json.loads(json.dumps(pb.Disturbance.paper().to_dict()))


def test_a_diverged_run_is_written_and_reported(tmp_path, capsys):
    # the paper's SM law leaves q1 (its zero dynamics) to itself: q1 runs away within 10 s
    out = tmp_path / "out"
    code, stdout, _ = run_cli(capsys, "simulate", "--controller", "smc", "--duration", "10",
                              "--dt", "1e-4", "--record-every", "100", "--out", out)
    assert code == 0
    record = json.loads((out / "metrics.json").read_text())
    assert record["status"] == "diverged"
    assert record["diverged_at"] is not None and 0 < record["diverged_at"] < 10
    assert f"diverged at t = {record['diverged_at']:.6g} s" in stdout
    _, rows = read_csv(out / "trajectory.csv")
    k_div = round(record["diverged_at"] / 1e-4)
    # rows k = 0, 100, 200, ... of the steps taken before the diverged state k_div
    assert rows.shape[0] == (k_div - 1) // 100 + 1
    assert np.all(np.isfinite(rows))


# -- design, version --------------------------------------------------------------------------

def test_design_lists_five_rules_with_gains_and_a1_a2(capsys):
    code, out, err = run_cli(capsys, "design", "--controller", "ts")
    assert code == 0 and err == ""
    for i in range(1, 6):
        assert f"rule {i}: q1^0 = {20 + 35 * (i - 1):.2f} deg" in out
    assert "rule 6" not in out
    for key in ("A =", "B^T =", "K =", "Pi =", "Gamma =", "L =", "closed-loop eigenvalues"):
        assert out.count(key) == 5, key
    assert out.count("A1 stabilizable: yes") == 5
    assert out.count("A2 no eigenvalue of S is a zero: yes") == 5
    assert out == pb.TSFuzzyRegulator.paper().describe() + "\n"


def test_design_uses_reference_params_and_switching_options(tmp_path, capsys):
    code, out, _ = run_cli(capsys, "design", "--controller", "smc", "--switching", "tanh",
                           "--phi", "0.2", "--amplitude", "0.5", "--params", _params_file(tmp_path))
    assert code == 0
    plant = pb.Pendubot(pb.PendubotParams(m2=0.4, I2=0.005))
    expected = pb.SlidingModeController.paper(plant, pb.Exosystem.sine(0.5), switching="tanh",
                                              phi=0.2)
    assert out == expected.describe() + "\n"


def test_cli_choices_come_from_the_registries(capsys):
    code, out, _ = run_cli(capsys, "simulate", "--help")
    assert code == 0
    for name in CONTROLLERS:
        assert name in out
    for name in SWITCHING:
        assert name in out


def test_version(capsys):
    code, out, err = run_cli(capsys, "--version")
    assert code == 0
    assert out.strip() == f"pendubot {pb.__version__}"


# -- bad input --------------------------------------------------------------------------------

def _bad_toml_files(tmp: Path) -> dict[str, Path]:
    files = {
        "invalid": "m1 = = 1\n",
        "unknown-key": "mass = 1.0\n",
        "negative-mass": "m1 = -0.5\n",
        "zero-mass": "m2 = 0.0\n",
        "lc1-beyond-l1": "lc1 = 0.5\n",
        "string-value": 'm1 = "heavy"\n',
        "nan-value": "g = nan\n",
    }
    out = {}
    for name, text in files.items():
        out[name] = tmp / f"{name}.toml"
        out[name].write_text(text)
    out["not-utf8"] = tmp / "binary.toml"
    out["not-utf8"].write_bytes(b"m1 = 1.0\n\xff\xfe\n")
    return out


OUT = "@OUT@"  # replaced by the output directory under test
SIM = ["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3", "--out", OUT]

BAD_INPUTS = {
    "no-command": [],
    "unknown-command": ["fly", "--out", OUT],
    "unknown-flag": [*SIM, "--warp", "9"],
    "missing-controller": ["simulate", "--duration", "0.01", "--out", OUT],
    "missing-out": ["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3"],
    "unknown-controller": ["simulate", "--controller", "pid", "--out", OUT],
    "unknown-method": [*SIM, "--method", "midpoint"],
    "unknown-switching": [*SIM, "--switching", "wobble"],
    "switching-for-ts": ["simulate", "--controller", "ts", "--switching", "sat", "--out", OUT],
    "unknown-disturbance": [*SIM, "--disturbance", "earthquake"],
    "zero-dt": [*SIM, "--dt", "0"],
    "negative-dt": [*SIM, "--dt", "-1e-4"],
    "nan-dt": [*SIM, "--dt", "nan"],
    "text-dt": [*SIM, "--dt", "fast"],
    "zero-duration": [*SIM, "--duration", "0"],
    "negative-duration": [*SIM, "--duration=-1"],
    "inf-duration": [*SIM, "--duration", "inf"],
    "dt-beyond-duration": [*SIM, "--duration", "0.001", "--dt", "0.01"],
    "duration-not-whole-steps": [*SIM, "--duration", "0.01", "--dt", "0.003"],
    "zero-record-every": [*SIM, "--record-every", "0"],
    "negative-record-every": [*SIM, "--record-every", "-2"],
    "fractional-record-every": [*SIM, "--record-every", "1.5"],
    "x0-three-entries": [*SIM, "--x0", "1,2,3"],
    "x0-five-entries": [*SIM, "--x0", "1,2,3,4,5"],
    "x0-not-numbers": [*SIM, "--x0", "a,b,c,d"],
    "x0-empty-entry": [*SIM, "--x0", "1,,0,0"],
    "x0-nan": [*SIM, "--x0", "nan,0,0,0"],
    "x0-inf": [*SIM, "--x0=0,-inf,0,0"],
    "nan-amplitude": [*SIM, "--amplitude", "nan"],
    "zero-omega": [*SIM, "--omega", "0"],
    "negative-omega": [*SIM, "--omega", "-1"],
    "zero-phi": [*SIM, "--switching", "sat", "--phi", "0"],
    "design-unknown-controller": ["design", "--controller", "lqg"],
    "design-missing-controller": ["design"],
    "design-given-out": ["design", "--controller", "ts", "--out", OUT],
    "reproduce-missing-out": ["reproduce"],
    "reproduce-zero-dt": ["reproduce", "--dt", "0", "--out", OUT],
    "reproduce-negative-duration": ["reproduce", "--duration", "-2", "--out", OUT],
}
PARAM_CASES = ["missing", "directory", "invalid", "unknown-key", "negative-mass", "zero-mass",
               "lc1-beyond-l1", "string-value", "nan-value", "not-utf8"]


def _snapshot(directory: Path) -> dict[str, bytes]:
    return {str(p.relative_to(directory)): p.read_bytes() if p.is_file() else b"<dir>"
            for p in sorted(directory.rglob("*"))}


def assert_one_line_error(code: int, out: str, err: str) -> None:
    assert code == 2
    assert out == ""
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("pendubot: error: ")
    assert "Traceback" not in err


@pytest.fixture
def old_result(tmp_path):
    """An output directory already holding a result that a failed run must not touch."""
    out = tmp_path / "previous"
    out.mkdir()
    (out / "trajectory.csv").write_text(HEADER + "\n0,1,2,3,4,5,6,7\n")
    (out / "metrics.json").write_text('{"status": "ok"}\n')
    return out


def _check_bad(capsys, argv, tmp_path, old_result):
    fresh = tmp_path / "fresh" / "out"
    for out in (old_result, fresh):
        before = _snapshot(old_result)
        code, stdout, err = run_cli(capsys, *(out if a == OUT else a for a in argv))
        assert_one_line_error(code, stdout, err)
        assert _snapshot(old_result) == before
        assert not (fresh / "trajectory.csv").exists() and not (fresh / "metrics.json").exists()


@pytest.mark.parametrize("argv", list(BAD_INPUTS.values()), ids=list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2_and_no_files(argv, tmp_path, old_result, capsys):
    _check_bad(capsys, argv, tmp_path, old_result)


@pytest.mark.parametrize("case", PARAM_CASES)
@pytest.mark.parametrize("command", ["simulate", "design"])
def test_bad_params_file_is_one_line_exit_2_and_no_files(case, command, tmp_path, old_result,
                                                         capsys):
    files = _bad_toml_files(tmp_path)
    path = {"missing": tmp_path / "nowhere.toml", "directory": tmp_path}.get(case) or files[case]
    argv = [command, "--controller", "smc", "--params", path]
    if command == "design":
        code, out, err = run_cli(capsys, *argv)
        assert_one_line_error(code, out, err)
    else:
        _check_bad(capsys, [*SIM, "--params", path], tmp_path, old_result)


def test_output_path_that_is_a_file_is_refused_and_kept(tmp_path, capsys):
    target = tmp_path / "result.txt"
    target.write_text("keep me\n")
    for out in (target, target / "sub"):
        code, stdout, err = run_cli(capsys, *(out if a == OUT else a for a in SIM))
        assert_one_line_error(code, stdout, err)
        assert target.read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.txt"]


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() == 0,
                    reason="root can write into read-only directories")
def test_unwritable_output_directory_is_refused(tmp_path, capsys):
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        code, stdout, err = run_cli(capsys, *(locked if a == OUT else a for a in SIM))
        assert_one_line_error(code, stdout, err)
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(0o700)


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
@pytest.mark.parametrize("out", ["/proc", "/proc/pendubot-cli-test"])
def test_output_directory_the_system_refuses_is_one_line(out, capsys):
    # /proc takes no new files or directories, even for root
    code, stdout, err = run_cli(capsys, *(out if a == OUT else a for a in SIM))
    assert_one_line_error(code, stdout, err)
    assert not Path(out, "trajectory.csv").exists()


def test_keyboard_interrupt_exits_130_without_files(monkeypatch, tmp_path, old_result, capsys):
    import pendubot.cli.main as cli

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "simulate", interrupted)
    before = _snapshot(old_result)
    code = main([str(old_result) if a == OUT else a for a in SIM])
    out, err = capsys.readouterr()
    assert code == 130
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert _snapshot(old_result) == before


def test_registry_refuses_unknown_names_listing_the_known_ones():
    with pytest.raises(pb.PendubotError) as exc:
        make_controller("pid")
    for name in CONTROLLERS:
        assert name in str(exc.value)
    with pytest.raises(pb.PendubotError, match="switching"):
        make_controller("ts", switching="sat")


# -- reproduce (pendubot.report.reproduce stood in for: the real one runs 20 s scenarios) -----

def _fake_report(monkeypatch, calls=None):
    module = types.ModuleType("pendubot.report")
    if calls is not None:
        def reproduce(out_dir, *, duration=20.0, dt=5e-5):
            calls.append((Path(out_dir), duration, dt))
            return Path(out_dir) / "report.md"
        module.reproduce = reproduce
    monkeypatch.setitem(sys.modules, "pendubot.report", module)
    # an earlier import of the real sub-module would otherwise answer `from ..report import`
    monkeypatch.delitem(sys.modules, "pendubot.report.reproduce", raising=False)


def test_reproduce_calls_the_report_layer_with_the_given_options(monkeypatch, tmp_path, capsys):
    calls: list = []
    _fake_report(monkeypatch, calls)
    code, out, err = run_cli(capsys, "reproduce", "--out", tmp_path / "rep", "--dt", "1e-4")
    assert code == 0, err
    assert calls == [(tmp_path / "rep", 20.0, 1e-4)]
    assert out.strip() == f"wrote {tmp_path / 'rep' / 'report.md'}"
    code, _, err = run_cli(capsys, "reproduce", "--out", tmp_path / "rep", "--dt", "30")
    assert_one_line_error(code, "", err)  # dt longer than reproduce's default duration
    assert len(calls) == 1


def test_reproduce_missing_from_the_installation_is_one_line(monkeypatch, tmp_path, capsys):
    _fake_report(monkeypatch)
    code, out, err = run_cli(capsys, "reproduce", "--out", tmp_path / "rep")
    assert code == 1
    assert len(err.splitlines()) == 1 and err.startswith("pendubot: error: ")
    assert not (tmp_path / "rep").exists()


# -- the installed script, end to end ---------------------------------------------------------

def test_installed_script_end_to_end(short_ts_run, tmp_path):
    script = Path(sys.executable).with_name("pendubot")
    assert script.exists(), f"console script not installed next to {sys.executable}"
    out = tmp_path / "run"
    proc = subprocess.run([str(script), "simulate", "--controller", "ts", *SHORT, "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "status      ok" in proc.stdout
    # the same run in-process wrote byte-identical files (apart from the recorded --out path)
    ref_dir, _ = short_ts_run
    assert (out / "trajectory.csv").read_bytes() == (ref_dir / "trajectory.csv").read_bytes()
    rec = json.loads((out / "metrics.json").read_text())
    ref = json.loads((ref_dir / "metrics.json").read_text())
    assert rec["metrics"] == ref["metrics"] and rec["config"] == ref["config"]
