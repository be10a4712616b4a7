"""Progress on stderr (and ``--quiet``), compile reports, and the lazy imports of the start-up."""

from __future__ import annotations

import io
import json
import subprocess
import sys
import textwrap

import numba
import pytest

import pendubot
from pendubot.cli.main import main
from pendubot.progress import Progress, as_progress

HEAVY = ("numba", "scipy", "control", "matplotlib")
MC = ["montecarlo", "--controller", "ts", "--runs", "3", "--duration", "0.2", "--dt", "1e-3",
      "--chunk-size", "2", "--seed", "1"]


def _modules_after(code: str, top_level: bool = True) -> set[str]:
    """Modules imported by a fresh interpreter running ``code`` (their top-level packages
    unless ``top_level`` is False)."""
    script = textwrap.dedent(code) + textwrap.dedent(f"""
        import json, sys
        print(json.dumps(sorted({{m.split(".")[0] if {top_level} else m for m in sys.modules}})))
    """)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    return set(json.loads(proc.stdout.splitlines()[-1]))


# -- lazy imports ---------------------------------------------------------------------------------

@pytest.mark.parametrize("flag", ["--version", "--help"])
def test_version_and_help_import_no_numba_scipy_control(flag):
    loaded = _modules_after(f"""
        import contextlib, io
        from pendubot.cli.main import main
        with contextlib.redirect_stdout(io.StringIO()) as out:
            assert main([{flag!r}]) == 0
        assert out.getvalue().strip(), "nothing printed"
    """)
    assert "pendubot" in loaded
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


def test_import_pendubot_imports_no_numba_until_a_name_is_used():
    loaded = _modules_after("import pendubot")
    assert not loaded & set(HEAVY)
    loaded = _modules_after("import pendubot as pb; pb.simulate")
    assert "numba" in loaded


def test_the_simulator_and_the_campaigns_import_no_python_control_until_a_design_needs_it():
    # python-control (and SciPy's signal package under it) takes about 1 s to import; only a
    # design step calls it (an LQR, transmission zeros), never the import of the packages
    loaded = _modules_after("""
        import pendubot.control, pendubot.simulation, pendubot.analysis.campaign
        import pendubot.analysis as a
        a.mean_abs_error
    """)
    assert "numba" in loaded
    assert "control" not in loaded


#: What importing the simulator and the campaigns must not load (python-control loads them
#: itself, when a design that needs it imports it).
NOT_FOR_A_CAMPAIGN = ("scipy.optimize", "scipy.integrate", "matplotlib")


def test_the_simulator_and_the_campaigns_import_no_optimize_integrate_or_matplotlib():
    # pendubot.simulation.batch imports pendubot.control.protocol: the control package must
    # not load every controller (exact's orbit search needs scipy.optimize and integrate)
    loaded = _modules_after("""
        import pendubot.simulation, pendubot.analysis.campaign, pendubot.analysis.scenario
        import pendubot.control.protocol
    """, top_level=False)
    assert "pendubot.simulation.batch" in loaded
    assert not loaded & set(NOT_FOR_A_CAMPAIGN), sorted(loaded & set(NOT_FOR_A_CAMPAIGN))
    controllers = {m for m in loaded if m.startswith("pendubot.control.")}
    assert controllers <= {"pendubot.control.protocol", "pendubot.control.base",
                           "pendubot.control.user"}, sorted(controllers)


def test_the_control_package_imports_a_controller_when_its_name_is_used():
    loaded = _modules_after("import pendubot.control", top_level=False)
    assert not {m for m in loaded if m.startswith("pendubot.control.")}
    assert not loaded & {"numba", "scipy", "control"}
    loaded = _modules_after("from pendubot.control import TSFuzzyRegulator", top_level=False)
    assert "pendubot.control.ts_fuzzy" in loaded
    assert not loaded & {"pendubot.control.exact", "pendubot.control.orbit",
                         "scipy.optimize", "control"}


def test_a_ts_montecarlo_imports_its_controller_only():
    # the registry names the built-ins by their builders' paths: looking one up imports it,
    # and no other (exact's orbit search alone takes some 0.2 s to import)
    loaded = _modules_after(f"""
        from pendubot.cli.main import build_parser
        from pendubot.control import CONTROLLERS, make_controller
        build_parser().parse_args({MC + ["--out", "unused"]!r})
        CONTROLLERS.summaries(), CONTROLLERS.names("swingup")
        make_controller("ts")
    """, top_level=False)
    assert "pendubot.control.ts_fuzzy" in loaded
    assert not loaded & {"pendubot.control.exact", "pendubot.control.orbit",
                         "pendubot.control.sliding_mode_regulator",
                         "pendubot.control.supervisor"}


def test_a_registered_builtin_is_its_class_builder():
    from pendubot.control import CONTROLLERS
    from pendubot.control.registry import ControllerSpec

    for name in CONTROLLERS:
        spec = CONTROLLERS[name]
        assert isinstance(spec, ControllerSpec) and spec.name == name
        assert spec.build.__self__.NAME == name
        assert spec.summary == CONTROLLERS.summaries()[name]
    assert CONTROLLERS["ts"].build == pendubot.TSFuzzyRegulator.paper


def test_a_second_ts_design_loads_its_rules_and_imports_no_python_control(tmp_path):
    # the rules (LQR gains, Francis solutions) are cached on disk beside the compiled code:
    # a later process loads them instead of importing python-control (about 1 s) and solving
    env = {**__import__("os").environ, "NUMBA_CACHE_DIR": str(tmp_path)}
    code = """
        import json, sys
        import pendubot as pb
        ts = pb.TSFuzzyRegulator.paper()
        print(json.dumps(["control" in sys.modules, ts.law_params().tolist()]))
    """
    runs = []
    for _ in range(2):
        proc = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                              text=True, env=env, timeout=300)
        assert proc.returncode == 0, proc.stderr
        runs.append(json.loads(proc.stdout.splitlines()[-1]))
    assert runs[0][0] is True and runs[1][0] is False
    assert runs[0][1] == runs[1][1]  # the same gains, to the last bit (JSON keeps the repr)
    assert list((tmp_path / "designs").rglob("*.pkl"))


def test_the_campaign_reports_import_matplotlib_only_to_draw():
    # the montecarlo command's parsing and its report module; the figure imports matplotlib
    loaded = _modules_after(f"""
        from pendubot.cli.main import build_parser
        import pendubot.report.campaigns
        build_parser().parse_args({MC + ["--out", "unused"]!r})
    """, top_level=False)
    assert "pendubot.report.campaigns" in loaded
    assert "matplotlib" not in loaded
    assert not loaded & {"pendubot.plots.figures", "pendubot.analysis.robustness",
                         "pendubot.analysis.robustness_swingup"}


def test_lazy_control_names_are_the_real_ones_and_listed():
    import pendubot.control as c
    from pendubot.control.protocol import bind
    from pendubot.control.registry import CONTROLLERS

    assert c.bind is bind and c.CONTROLLERS is CONTROLLERS
    for name in c.__all__:
        assert getattr(c, name) is not None and name in dir(c)
    with pytest.raises(AttributeError, match="no_such_name"):
        c.no_such_name  # noqa: B018


def test_the_command_freezes_its_heap_and_a_call_with_arguments_does_not():
    # gc.freeze: the collector leaves the imported modules alone (each full collection and
    # the exit went over them again); a caller passing argv keeps its process as it was
    proc = subprocess.run([sys.executable, "-c", textwrap.dedent("""
        import contextlib, gc, io, sys
        from pendubot.cli.main import main
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["--version"]) == 0
            assert gc.get_freeze_count() == 0
            sys.argv = ["pendubot", "--version"]
            assert main() == 0
        assert gc.get_freeze_count() > 0
    """)], capture_output=True, text=True, timeout=120, check=False)
    assert proc.returncode == 0, proc.stderr


def test_lazy_analysis_names_are_the_real_ones_and_listed():
    import pendubot.analysis as a
    from pendubot.analysis.internal import InternalDynamicsAnalysis
    from pendubot.analysis.metrics import mean_abs_error

    assert a.InternalDynamicsAnalysis is InternalDynamicsAnalysis
    assert a.mean_abs_error is mean_abs_error
    for name in a.__all__:
        assert getattr(a, name) is not None and name in dir(a)
    with pytest.raises(AttributeError, match="no_such_name"):
        a.no_such_name  # noqa: B018


def test_lazy_names_are_the_real_ones_and_listed():
    from pendubot.simulation import simulate
    from pendubot.control import TSFuzzyRegulator

    assert pendubot.simulate is simulate
    assert pendubot.TSFuzzyRegulator is TSFuzzyRegulator
    for name in pendubot.__all__:
        assert getattr(pendubot, name) is not None
        assert name in dir(pendubot)
    with pytest.raises(AttributeError, match="no_such_name"):
        pendubot.no_such_name  # noqa: B018


def test_a_subcommand_help_still_lists_its_options(capsys):
    assert main(["montecarlo", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--controller NAME" in out and "ts, smc, smr, exact" in " ".join(out.split())
    assert "--quiet" in out and "--spread" in out


# -- progress -------------------------------------------------------------------------------------

def test_montecarlo_reports_its_runs_on_stderr(tmp_path, capsys):
    assert main(MC + ["--out", str(tmp_path / "mc")]) == 0
    captured = capsys.readouterr()
    assert "montecarlo: 3 runs of ts" in captured.err
    assert "3/3" in captured.err  # the bar at its end
    assert "montecarlo: 3 runs" not in captured.out  # results only on stdout
    assert "success rate" in captured.out


@pytest.mark.parametrize("where", ["after", "before", "no-progress"])
def test_quiet_prints_nothing_on_stderr(tmp_path, capsys, where):
    args = {"after": MC + ["--quiet"], "before": ["--quiet"] + MC,
            "no-progress": MC + ["--no-progress"]}[where]
    assert main(args + ["--out", str(tmp_path / "mc")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "success rate" in captured.out


def test_compiles_reports_a_compilation_and_not_a_compiled_call():
    @numba.njit
    def fresh(x):  # not cached: a first call compiles
        return x + 1.0

    stream = io.StringIO()
    with Progress(stream).compiles():
        fresh(1.0)
    first = stream.getvalue().splitlines()
    assert len(first) == 2, first
    assert first[0].startswith("compiling ") and "fresh" in first[0]
    assert first[1].startswith("compiled ") and "fresh" in first[1] and first[1].endswith(" s")
    with Progress(stream).compiles():
        fresh(2.0)  # compiled already: nothing to report
    assert stream.getvalue().splitlines() == first


def test_silent_progress_reports_nothing():
    @numba.njit
    def fresh2(x):
        return x * 2.0

    silent = Progress.silent()
    with silent.compiles(), silent.bar(2, "x") as bar:
        silent.note("not shown")
        fresh2(1.0)
        bar.update(2)
    assert not silent.enabled


def test_as_progress_accepts_bools_and_refuses_other_values():
    stream = io.StringIO()
    assert as_progress(None).enabled is False and as_progress(False).enabled is False
    assert as_progress(True, stream).stream is stream
    p = Progress(stream)
    assert as_progress(p) is p
    with pytest.raises(pendubot.PendubotError, match="progress"):
        as_progress("yes")


def test_a_bar_left_by_an_error_clears_its_line_and_a_finished_one_stays():
    stream = io.StringIO()
    p = Progress(stream)
    with pytest.raises(ValueError):
        with p.bar(3, "work") as bar:
            bar.update(1)
            raise ValueError("boom")
    failed = stream.getvalue()
    assert "work" in failed and "\n" not in failed  # drawn, then overwritten with blanks
    assert failed.endswith("\r")
    stream = io.StringIO()
    with Progress(stream).bar(2, "work") as bar:
        bar.update(2)
    done = stream.getvalue()
    assert "2/2" in done and done.endswith("\n")  # a finished bar keeps its last line
