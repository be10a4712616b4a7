"""``pendubot leaderboard``: scoring a file, running the task, and bad input (exit 2, one line)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from pendubot.analysis import leaderboard as lb
from pendubot.cli.main import main

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks" / \
    "double-pendulum-leaderboard"
needs_shared = pytest.mark.skipif(
    not SHARED.is_dir(), reason=f"the shared benchmark folder {SHARED} is absent (it sits beside "
                                "the repository clone in CI and on the project machine)")

#: README, "Published entries": score of the iLQR + Riccati-gain tracker.
PUBLISHED_SCORE = {"v1": 0.8467776957, "v2": 0.5360782662}


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, out, err):
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1 and err.startswith("pendubot: error: ")
    assert "Traceback" not in err


@needs_shared
@pytest.mark.parametrize("version", ["v1", "v2"])
def test_score_json_is_one_object_with_the_published_score(version, capsys):
    code, out, err = run_cli(capsys, "leaderboard", "--score",
                             SHARED / f"{version}_ilqr_riccati_lqr.csv", "--version", version,
                             "--json")
    assert code == 0 and err == ""
    values = json.loads(out)
    assert tuple(values) == lb.SCORE_FIELDS
    assert values["success"] is True
    assert values["score"] == pytest.approx(PUBLISHED_SCORE[version], rel=1e-6)


def test_score_table_names_every_criterion(tmp_path, capsys):
    T = np.arange(5000) * lb.TASK_DT
    path = lb.write_trajectory(tmp_path / "down.csv", T, np.zeros((5000, 4)), np.full(5000, 0.5))
    code, out, err = run_cli(capsys, "leaderboard", "--score", path, "--version", "v1")
    assert code == 0 and err == ""
    for label in ("success", "swing-up time", "energy", "max torque", "integrated torque",
                  "torque cost", "torque smoothness", "velocity cost", "score"):
        assert label in out
    assert "no" in out.splitlines()[1]  # never up: no success
    lines = {line[:21].strip(): line[21:].split() for line in out.splitlines()[1:]}
    # 0.5 N m held over 4999 steps of 2 ms
    assert float(lines["integrated torque"][0]) == pytest.approx(0.5 * 9.998, rel=1e-12)
    assert lines["integrated torque"][1:] == ["N", "m", "s"]
    assert float(lines["torque cost"][0]) == pytest.approx(0.25 * 9.998, rel=1e-12)


def test_running_the_task_writes_their_trajectory_and_the_score(tmp_path, capsys):
    out_dir = tmp_path / "run"
    code, out, err = run_cli(capsys, "leaderboard", "--version", "v2", "--controller", "ts",
                             "--out", out_dir)
    # stderr holds nothing but the compile notes of a first run after an edit (which worker
    # compiles first depends on the order of the suite)
    assert code == 0 and all(line.startswith(("compiling ", "compiled "))
                             for line in err.splitlines())
    assert sorted(p.name for p in out_dir.iterdir()) == ["score.json", "trajectory.csv"]
    assert (out_dir / "trajectory.csv").read_text().splitlines()[0] == ",".join(lb.CSV_COLUMNS)
    T, X, U = lb.read_trajectory(out_dir / "trajectory.csv")
    assert T.size == 5000 and np.abs(U).max() <= 6.0
    record = json.loads((out_dir / "score.json").read_text())
    rescored = lb.score_file(out_dir / "trajectory.csv", "v2").to_dict()
    assert {k: record[k] for k in lb.SCORE_FIELDS} == rescored
    assert record["version"] == "v2" and record["controller"] == "ts"
    assert record["trajectory"]["rows"] == 5000
    assert "wrote" in out


@pytest.fixture
def old_result(tmp_path):
    out = tmp_path / "previous"
    out.mkdir()
    (out / "score.json").write_text('{"score": 1}\n')
    return out


def _bad_file(tmp_path: Path) -> Path:
    path = tmp_path / "bad.csv"
    path.write_text("t,q1,q2,dq1,dq2,u,tau\n0,0,0,0,0,0,0\n")
    return path


@pytest.mark.parametrize("argv", [
    ["--version", "v1"],                                       # neither --score nor --controller
    ["--version", "v3", "--score", "{bad}"],
    ["--score", "{bad}"],                                      # no --version
    ["--version", "v1", "--score", "{bad}"],                   # wrong header
    ["--version", "v1", "--score", "{missing}"],
    ["--version", "v1", "--score", "{bad}", "--controller", "ts", "--out", "{out}"],
    ["--version", "v1", "--score", "{bad}", "--out", "{out}"],
    ["--version", "v1", "--controller", "ts"],                 # no --out
    ["--version", "v1", "--controller", "pid", "--out", "{out}"],
    ["--version", "v1", "--controller", "smc", "--out", "{out}"],  # no design for this plant
])
def test_bad_input_is_one_line_exit_2_and_touches_no_result(argv, tmp_path, old_result, capsys):
    subs = {"{bad}": str(_bad_file(tmp_path)), "{missing}": str(tmp_path / "nope.csv"),
            "{out}": str(old_result)}
    code, out, err = run_cli(capsys, "leaderboard", *(subs.get(a, a) for a in argv))
    assert_one_line_error(code, out, err)
    assert sorted(p.name for p in old_result.iterdir()) == ["score.json"]
    assert (old_result / "score.json").read_text() == '{"score": 1}\n'


def test_controller_all_ranks_every_swingup_law_by_the_score_of_its_file(tmp_path, capsys):
    code, out, err = run_cli(capsys, "leaderboard", "--version", "v1", "--controller", "all",
                             "--out", tmp_path / "all", "--json")
    assert code == 0, err
    ranking = json.loads(out)["ranking"]
    assert [r["entry"] for r in ranking] and len(ranking) == len(lb.swingup_variants())
    scores = [r["score"] for r in ranking]
    assert scores == sorted(scores, reverse=True)
    for r in ranking:  # each entry's file, scored afresh, gives its row
        again = lb.score_file(tmp_path / "all" / r["entry"] / "trajectory.csv", "v1")
        assert again.score == pytest.approx(r["score"], abs=1e-12)


def test_controller_all_refuses_swingup(tmp_path, capsys):
    assert_one_line_error(*run_cli(capsys, "leaderboard", "--version", "v1", "--controller",
                                   "all", "--swingup", "energy", "--out", tmp_path / "x"))
