"""Result sets are all or nothing: staged, published by rename, never mixed, never half-left."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

import pendubot as pb
from pendubot.analysis.scenario import Scenario
from pendubot.cli.main import main
from pendubot.errors import PendubotError
from pendubot.io import check_out_dir, result_dir, results_kind, write_json

SIM = ["simulate", "--controller", "smc", "--duration", "0.01", "--dt", "1e-3"]


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def listing(root: Path) -> list[str]:
    """Every path under ``root`` (hidden ones too), relative, sorted."""
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_a_set_is_published_whole_into_a_new_folder_with_missing_parents(tmp_path):
    out = tmp_path / "a" / "b" / "run"
    with result_dir(out, "simulate") as stage:
        (stage / "trajectory.csv").write_text("t\n0\n")
        (stage / "metrics.json").write_text("{}")
        assert not out.exists()  # nothing visible before the block ends
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "trajectory.csv"]
    assert listing(tmp_path) == ["a", "a/b", "a/b/run", "a/b/run/metrics.json",
                                 "a/b/run/trajectory.csv"]


def test_a_failure_leaves_the_file_system_as_it_was_without_empty_folders(tmp_path):
    out = tmp_path / "new" / "run"
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)):
            with result_dir(out, "simulate") as stage:
                (stage / "trajectory.csv").write_text("partial")
                raise exc
        assert listing(tmp_path) == []


def test_a_failure_keeps_the_previous_set_byte_for_byte(tmp_path):
    out = tmp_path / "run"
    with result_dir(out, "simulate") as stage:
        (stage / "trajectory.csv").write_text("old")
        (stage / "metrics.json").write_text("old")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(RuntimeError):
        with result_dir(out, "simulate") as stage:
            (stage / "metrics.json").write_text("new")
            raise RuntimeError("disk full")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert listing(tmp_path) == ["run", "run/metrics.json", "run/trajectory.csv"]


def test_an_os_error_in_the_block_is_one_pendubot_error(tmp_path):
    with pytest.raises(PendubotError, match="cannot write results"):
        with result_dir(tmp_path / "run", "simulate") as stage:
            (stage / ("x" * 300)).write_text("name too long")
    assert listing(tmp_path) == []


def test_a_new_set_of_the_same_command_replaces_the_old_one_whole(tmp_path):
    out = tmp_path / "rob"
    with result_dir(out, "robustness") as stage:
        for name in ("robustness.json", "robustness_ts.png", "robustness_smc.png",
                     "robustness_scores.png"):
            (stage / name).write_text("all")
    with result_dir(out, "robustness") as stage:
        (stage / "robustness.json").write_text("ts")
        (stage / "robustness_ts.png").write_text("ts")
    assert sorted(p.name for p in out.iterdir()) == ["robustness.json", "robustness_ts.png"]
    assert listing(tmp_path) == ["rob", "rob/robustness.json", "rob/robustness_ts.png"]


def test_another_commands_results_are_refused_unless_forced_then_replaced_whole(tmp_path):
    out = tmp_path / "dir"
    with result_dir(out, "simulate") as stage:
        (stage / "trajectory.csv").write_text("sim")
        (stage / "metrics.json").write_text("sim")
    assert results_kind(out) == "simulate"
    with pytest.raises(PendubotError, match="pendubot simulate.*--force"):
        check_out_dir(out, "compare")
    with pytest.raises(PendubotError, match="--force"):
        with result_dir(out, "compare") as stage:
            pass
    with result_dir(out, "compare", force=True) as stage:
        (stage / "compare.json").write_text("cmp")
    assert sorted(p.name for p in out.iterdir()) == ["compare.json"]


def test_a_result_set_with_its_animations_can_be_written_again(tmp_path):
    # reproduce writes anim_<name>.gif, compare --animate NAME.gif or .mp4: running the same
    # command into the same folder again (make demo twice) replaces them
    for kind, files in (("reproduce", ["report.md", "anim_ts.gif"]),
                        ("compare", ["compare.json", "compare.mp4"])):
        out = tmp_path / kind
        for _ in range(2):
            with result_dir(out, kind) as stage:
                for name in files:
                    (stage / name).write_text(kind)
        assert sorted(p.name for p in out.iterdir()) == sorted(files)


def test_a_folder_with_foreign_files_is_never_replaced(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    for force in (False, True):
        with pytest.raises(PendubotError, match="did not write.*notes.txt"):
            check_out_dir(tmp_path, "simulate", force=force)
    assert (tmp_path / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("bad, match", [
    ("", "must not be empty"), ("   ", "must not be empty"), (None, "must be a path"),
    ("x" * 256, "256 bytes"), (os.path.join("ok", "y" * 300), "300 bytes"),
])
def test_bad_output_paths_are_one_clean_error(tmp_path, monkeypatch, bad, match):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PendubotError, match=match):
        check_out_dir(bad, "simulate")
    assert listing(tmp_path) == []


def test_the_current_directory_and_a_file_are_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(PendubotError, match="current directory"):
        check_out_dir(".", "simulate")
    (tmp_path / "f").write_text("x")
    with pytest.raises(PendubotError, match="not a directory"):
        check_out_dir("f", "simulate")


def test_write_json_refuses_a_non_json_value_naming_where_and_writes_nothing(tmp_path):
    with pytest.raises(PendubotError, match=r"metrics.controller.settings.floquet\[0\].*complex"):
        write_json(tmp_path / "metrics.json",
                   {"controller": {"settings": {"floquet": [1 + 2j]}}})
    with pytest.raises(PendubotError, match="object"):
        write_json(tmp_path / "metrics.json", {"x": object()})
    assert list(tmp_path.iterdir()) == []


def test_write_json_keeps_numbers_and_writes_non_finite_as_null(tmp_path):
    write_json(tmp_path / "m.json", {"a": np.float64(1.5), "b": np.int64(3), "c": np.nan,
                                     "d": np.array([1.0, np.inf]), "e": np.bool_(True)})
    assert json.loads((tmp_path / "m.json").read_text()) == {
        "a": 1.5, "b": 3, "c": None, "d": [1.0, None], "e": True}


# -- through the command line ---------------------------------------------------------------------

def test_cli_refuses_an_empty_out_and_another_commands_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(capsys, *SIM, "--out", "")
    assert code == 2 and err.count("\n") == 1 and "must not be empty" in err
    assert listing(tmp_path) == []
    (tmp_path / "cmp").mkdir()
    (tmp_path / "cmp" / "compare.json").write_text("{}")
    code, _, err = run_cli(capsys, *SIM, "--out", "cmp")
    assert code == 2 and err.count("\n") == 1 and "--force" in err
    assert listing(tmp_path) == ["cmp", "cmp/compare.json"]
    code, _, err = run_cli(capsys, *SIM, "--out", "cmp", "--force")
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / "cmp").iterdir()) == ["metrics.json",
                                                                  "trajectory.csv"]


def test_simulate_refuses_a_bad_out_before_it_designs(tmp_path, capsys, monkeypatch):
    # the design may compile and say so on stderr (a cold cache): a refused --out must come
    # first, so that its one line is all the user sees
    import pendubot.cli.main as cli

    def no_design(*args, **kwargs):
        raise AssertionError("designed before checking --out")

    monkeypatch.setattr(cli, "_design", no_design)
    (tmp_path / "cmp").mkdir()
    (tmp_path / "cmp" / "compare.json").write_text("{}")
    code, _, err = run_cli(capsys, *SIM, "--out", tmp_path / "cmp")
    assert code == 2 and err.count("\n") == 1 and "--force" in err


def test_cli_a_bad_input_leaves_no_folder(tmp_path, capsys):
    out = tmp_path / "deep" / "run"
    code, _, err = run_cli(capsys, *SIM, "--x0", "0,0,5000,0", "--out", out)
    assert code == 2 and err.count("\n") == 1
    assert listing(tmp_path) == []


def test_simulate_exact_writes_its_settings_as_json(tmp_path, capsys):
    out = tmp_path / "exact"
    code, _, err = run_cli(capsys, "simulate", "--controller", "exact", "--amplitude", "0.5",
                           "--duration", "0.01", "--dt", "1e-3", "--out", out)
    assert code == 0, err
    record = json.loads((out / "metrics.json").read_text())
    floquet = record["controller"]["settings"]["floquet"]
    design = pb.ExactRegulator.paper(reference=pb.Exosystem.sine(0.5))
    assert np.allclose([complex(re, im) for re, im in floquet], design.floquet)


def test_robustness_all_then_one_controller_does_not_mix(tmp_path):
    from pendubot.report.campaigns import robustness

    short = Scenario(duration=0.2, dt=1e-3)
    out = tmp_path / "rob"
    robustness(["ts", "smc"], out, scenario=short, categories=("delay",))
    assert {"robustness_ts.png", "robustness_smc.png", "robustness_scores.png"} <= {
        p.name for p in out.iterdir()}
    robustness(["ts"], out, scenario=short, categories=("delay",))
    assert sorted(p.name for p in out.iterdir()) == ["robustness.csv", "robustness.json",
                                                     "robustness.md", "robustness_ts.png"]
    assert list(json.loads((out / "robustness.json").read_text())["scores"]) == ["ts"]
    assert [p.name for p in tmp_path.iterdir()] == ["rob"]  # no staging or old set left
