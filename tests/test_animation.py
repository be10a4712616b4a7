"""Animations: frames by time, what a frame draws, GIF and MP4 files, the
divergence, ``Result.read`` and the ``animate`` command's errors.

Runs are short (2 s at dt = 5e-4) and frame rates low, so every file renders in a second or so.
Positions are checked on the artists' data against the kinematics written out here (the
planar two-link arm, angles of corrections.md), not against pixels.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

import pendubot as pb
from pendubot.animation import build_animation, frame_times
from pendubot.cli.main import main
from pendubot.control import make_controller

DT = 5e-4
DURATION = 2.0


@pytest.fixture(scope="module")
def plant():
    return pb.Pendubot()


@pytest.fixture(scope="module")
def ts_run(plant):
    return pb.simulate(plant, pb.TSFuzzyRegulator.paper(plant), duration=DURATION, dt=DT,
                       record_every=4)


@pytest.fixture(scope="module")
def diverged_run(plant):
    """The paper's sliding mode, whose q1 runs away (here, at dt = 5e-4, at about 4.5 s)."""
    res = pb.simulate(plant, make_controller("smc", plant, pb.Exosystem.sine()), duration=6.0,
                      dt=DT, record_every=4)
    assert res.status == "diverged" and 1.0 < res.diverged_at < 6.0
    return res


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A ``pendubot simulate`` output directory (TS, 2 s)."""
    out = tmp_path_factory.mktemp("run")
    assert main(["simulate", "--controller", "ts", "--duration", str(DURATION), "--dt", str(DT),
                 "--record-every", "4", "--out", str(out)]) == 0
    return out


def expected_arm(params, q1, q2):
    """Elbow and tip: l1 (cos q1, sin q1) and elbow + l2 (cos(q1+q2), sin(q1+q2)); l2 = 2 lc2
    (Table 1 has no l2)."""
    l1 = params.l1
    l2 = getattr(params, "l2", None) or 2 * params.lc2
    ex, ey = l1 * math.cos(q1), l1 * math.sin(q1)
    return (ex, ey), (ex + l2 * math.cos(q1 + q2), ey + l2 * math.sin(q1 + q2))


def row_at(res, t):
    """The last recorded row at or before t."""
    return int(np.nonzero(res.t <= t + 1e-12)[0][-1])


# -- frames by time ---------------------------------------------------------------------------

@pytest.mark.parametrize("fps, speed", [(10, 1.0), (12, 2.0), (5, 0.5), (30, 1.0)])
def test_frame_count_is_duration_times_fps_over_speed(ts_run, fps, speed):
    times, at_div = frame_times(ts_run, fps, speed)
    assert not at_div
    assert times.size == round(DURATION * fps / speed)
    np.testing.assert_allclose(np.diff(times), speed / fps, rtol=1e-12)
    assert times[0] == 0.0 and times[-1] < DURATION


def test_frames_are_sampled_by_time_not_by_row(plant, ts_run):
    fine = pb.simulate(plant, pb.TSFuzzyRegulator.paper(plant), duration=DURATION, dt=DT,
                       record_every=1)
    a = build_animation(ts_run, fps=10)
    b = build_animation(fine, fps=10)
    assert a.n_frames == b.n_frames == 20
    for i in (3, 17):
        a.draw(i)
        b.draw(i)
        # both show the state at the frame's time (rows of both runs exist there)
        np.testing.assert_allclose(a.panels[0].link2.get_data(), b.panels[0].link2.get_data(),
                                   atol=1e-12)


def test_stop_and_start_window_the_frames(ts_run):
    times, _ = frame_times(ts_run, 10, 1.0, start=0.5, stop=1.5)
    assert times.size == 10
    np.testing.assert_allclose(times, 0.5 + 0.1 * np.arange(10))


# -- what a frame draws -----------------------------------------------------------------------

def test_links_and_tip_lie_where_the_kinematics_put_them(ts_run):
    anim = build_animation(ts_run, fps=10)
    p = anim.panels[0]
    params = pb.PendubotParams()
    for i in (0, 7, 19):
        anim.draw(i)
        k = row_at(ts_run, anim.times[i])
        (ex, ey), (tx, ty) = expected_arm(params, ts_run.q1[k], ts_run.q2[k])
        x1, y1 = p.link1.get_data()
        x2, y2 = p.link2.get_data()
        np.testing.assert_allclose([x1[0], y1[0], x1[1], y1[1]], [0, 0, ex, ey], atol=1e-12)
        np.testing.assert_allclose([x2[0], y2[0], x2[1], y2[1]], [ex, ey, tx, ty], atol=1e-12)
        # the trail ends at the tip
        tr_x, tr_y = p.trail.get_data()
        np.testing.assert_allclose([tr_x[-1], tr_y[-1]], [tx, ty], atol=1e-12)
        assert f"{anim.times[i]:.2f}" in p.time_text.get_text()


def test_ghost_is_link2_at_the_reference_angle(ts_run):
    anim = build_animation(ts_run, fps=10)
    p = anim.panels[0]
    params = pb.PendubotParams()
    for i in (4, 15):
        anim.draw(i)
        k = row_at(ts_run, anim.times[i])
        (ex, ey), (gx, gy) = expected_arm(params, ts_run.q1[k], ts_run.y_ref[k])
        gxs, gys = p.ghost.get_data()
        np.testing.assert_allclose([gxs[0], gys[0], gxs[1], gys[1]], [ex, ey, gx, gy],
                                   atol=1e-12)


def test_side_plots_and_torque_bar_advance_with_the_frames(ts_run):
    anim = build_animation(ts_run, fps=10)
    p = anim.panels[0]
    anim.draw(5)
    t_q2, _ = p.q2_line.get_data()
    t_tau, _ = p.tau_line.get_data()
    assert t_q2[-1] <= anim.times[5] + 1e-12 and t_tau[-1] <= anim.times[5] + 1e-12
    assert t_q2[-1] > anim.times[4]
    k = row_at(ts_run, anim.times[5])
    assert p.tau_bar.get_width() == pytest.approx(
        np.clip(ts_run.tau[k] / p.tau_scale, -1, 1) * p.reach)
    assert f"{ts_run.tau[k]:+.2f}" in p.tau_text.get_text()


def test_a_given_link2_length_is_used(ts_run):
    """With an ``l2`` on the parameters, link 2 is drawn with it (getattr fallback otherwise)."""
    from pendubot.model import link2_length

    class WithL2:
        lc2 = 0.1635
        l2 = 0.25

    assert link2_length(WithL2()) == 0.25
    assert link2_length(pb.PendubotParams()) == pytest.approx(2 * 0.1635)


# -- divergence -------------------------------------------------------------------------------

def test_a_diverged_run_stops_at_the_divergence_and_says_so(diverged_run, tmp_path):
    fps = 4
    anim = build_animation(diverged_run, fps=fps)
    td = diverged_run.diverged_at
    assert anim.at_divergence
    assert anim.n_frames == math.floor(td * fps + 1e-9) + 1
    assert anim.times[-1] == td and np.all(anim.times[:-1] < td)
    p = anim.panels[0]
    anim.draw(0)
    assert p.diverged_text.get_text() == ""
    anim.draw(anim.n_frames - 1)
    assert p.diverged_text.get_text() == f"diverged at t = {td:.4g} s"
    info = anim.save(tmp_path / "div.gif", dpi=40)
    with Image.open(info.path) as im:
        assert im.n_frames == anim.n_frames
        im.seek(im.n_frames - 1)
        assert im.info["duration"] >= 1000  # held


# -- files ------------------------------------------------------------------------------------

def test_gif_decodes_with_that_many_frames_in_real_time(ts_run, tmp_path):
    fps = 15
    info = pb.animate(ts_run, tmp_path / "run.gif", fps=fps, dpi=40)
    assert info.frames == DURATION * fps
    with Image.open(info.path) as im:
        assert im.format == "GIF" and im.n_frames == DURATION * fps
        total = 0
        for i in range(im.n_frames):
            im.seek(i)
            total += im.info["duration"]
    assert total == pytest.approx(1000 * DURATION, abs=10)  # real time at speed 1
    assert info.size_bytes == info.path.stat().st_size > 0
    assert [p.name for p in tmp_path.iterdir()] == ["run.gif"]  # no temporary left


def test_speed_two_halves_the_frames_and_the_playing_time(ts_run, tmp_path):
    info = pb.animate(ts_run, tmp_path / "fast.gif", fps=10, speed=2.0, dpi=40)
    with Image.open(info.path) as im:
        assert im.n_frames == 10


def test_mp4_is_written_with_that_many_frames(ts_run, tmp_path):
    import imageio_ffmpeg

    info = pb.animate(ts_run, tmp_path / "run.mp4", fps=10, dpi=40)
    head = info.path.read_bytes()[:12]
    assert head[4:8] == b"ftyp"
    n, secs = imageio_ffmpeg.count_frames_and_secs(str(info.path))
    assert n == DURATION * 10
    assert secs == pytest.approx(DURATION, abs=0.15)


def test_side_by_side_has_one_panel_per_run_on_one_clock(plant, diverged_run, tmp_path):
    ts6 = pb.simulate(plant, pb.TSFuzzyRegulator.paper(plant), duration=6.0, dt=DT,
                      record_every=4)
    anim = build_animation({"ts": ts6, "smc": diverged_run}, fps=4)
    assert len(anim.panels) == 2 and anim.n_frames == 24 and not anim.at_divergence
    anim.draw(23)
    p_div = anim.panels[1]
    # the diverged run stays on its last state before the divergence, with its label
    k = row_at(diverged_run, diverged_run.diverged_at)
    (_, _), (tx, ty) = expected_arm(pb.PendubotParams(), diverged_run.q1[k], diverged_run.q2[k])
    x2, y2 = p_div.link2.get_data()
    np.testing.assert_allclose([x2[1], y2[1]], [tx, ty], atol=1e-12)
    assert p_div.diverged_text.get_text().startswith("diverged at t = ")
    info = anim.save(tmp_path / "both.gif", dpi=30)
    with Image.open(info.path) as im:
        assert im.n_frames == 24


@pytest.mark.parametrize("kwargs, word", [
    ({"fps": 0}, "fps"), ({"fps": -3}, "fps"), ({"fps": 500}, "fps"),
    ({"fps": float("nan")}, "fps"), ({"speed": 0}, "speed"), ({"speed": "fast"}, "speed"),
    ({"start": 5.0}, "start"), ({"stop": 0.0}, "stop"), ({"dpi": 0}, "dpi"),
])
def test_bad_options_raise_one_error_and_write_nothing(ts_run, tmp_path, kwargs, word):
    with pytest.raises(pb.PendubotError, match=word):
        pb.animate(ts_run, tmp_path / "x.gif", **kwargs)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("name", ["x.avi", "x", "x.gif.txt"])
def test_unknown_suffix_is_refused(ts_run, tmp_path, name):
    with pytest.raises(pb.PendubotError, match="must end in"):
        pb.animate(ts_run, tmp_path / name)
    assert list(tmp_path.iterdir()) == []


# -- Result.read ------------------------------------------------------------------------------

def test_result_read_gives_back_the_simulated_run(run_dir, ts_run):
    res = pb.Result.read(run_dir)
    np.testing.assert_array_equal(res.table(), ts_run.table())
    assert res.status == ts_run.status and res.diverged_at == ts_run.diverged_at
    assert res.dt == DT and res.config["plant_params"] == ts_run.config["plant_params"]
    assert res.metrics() == pytest.approx(ts_run.metrics())


# -- the command ------------------------------------------------------------------------------

def test_animate_command_writes_the_gif(run_dir, tmp_path, capsys):
    out = tmp_path / "sub" / "run.gif"
    assert main(["animate", str(run_dir), "--out", str(out), "--fps", "5", "--dpi", "40",
                 "--no-trail"]) == 0
    text = capsys.readouterr().out
    assert f"wrote {out}: 10 frames at 5 fps" in text
    with Image.open(out) as im:
        assert im.n_frames == 10


def _corrupt(run_dir, tmp_path, what):
    import shutil

    bad = tmp_path / "bad"
    shutil.copytree(run_dir, bad)
    csv = bad / "trajectory.csv"
    if what == "garbage":
        csv.write_text("t,q1,q2,dq1,dq2,u,tau,y_ref\n0,1,2\nnot,a,number\n")
    elif what == "header":
        csv.write_text("a,b\n1,2\n")
    elif what == "truncated":
        lines = csv.read_text().splitlines()
        csv.write_text("\n".join(lines[:50]) + "\n0.1,1,2")
    elif what == "json":
        (bad / "metrics.json").write_text("{not json")
    elif what == "no-csv":
        csv.unlink()
    return bad


@pytest.mark.parametrize("case, argv_tail, word", [
    ("missing", ["--fps", "5"], "not found"),
    ("garbage", ["--fps", "5"], "trajectory.csv"),
    ("header", ["--fps", "5"], "header"),
    ("truncated", ["--fps", "5"], "trajectory.csv"),
    ("json", ["--fps", "5"], "metrics.json"),
    ("no-csv", ["--fps", "5"], "trajectory.csv"),
    ("good", ["--fps", "0"], "fps"),
    ("good", ["--fps", "x"], "fps"),
    ("good", ["--speed", "-1"], "speed"),
    ("good", ["--stop", "-1"], "stop"),
])
def test_animate_command_bad_input_is_one_line_exit_2_nothing_written(
        run_dir, tmp_path, capsys, case, argv_tail, word):
    src = {"missing": tmp_path / "nope", "good": run_dir}.get(case) or _corrupt(run_dir,
                                                                              tmp_path, case)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    code = main(["animate", str(src), "--out", str(out_dir / "a.gif"), *argv_tail])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("pendubot: error:") and word in err
    assert list(out_dir.iterdir()) == []


def test_animate_command_unknown_suffix(run_dir, tmp_path, capsys):
    code = main(["animate", str(run_dir), "--out", str(tmp_path / "a.webm")])
    err = capsys.readouterr().err
    assert code == 2 and "must end in .gif or .mp4" in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []


# -- reproduce and compare --------------------------------------------------------------------

def test_report_section_embeds_a_small_gif_per_controller_and_says_its_size(
        ts_run, diverged_run, tmp_path):
    import io

    from pendubot.report import reproduce
    from pendubot.report.animations import animation_section

    sec = animation_section({"ts": ts_run, "smc": diverged_run}, seconds=1.0, fps=5, dpi=30)
    assert [n for n, _ in sec.files] == ["anim_ts.gif", "anim_smc.gif"]
    for name, data in sec.files:
        assert f"]({name})" in sec.body
        assert f"{len(data) / 1024:.0f} KiB" in sec.body
        with Image.open(io.BytesIO(data)) as im:
            assert im.n_frames == 5  # the first 1 s at 5 fps
    path = reproduce(tmp_path, duration=0.4, dt=1e-3, beyond=False, extra_sections=[sec])
    text = path.read_text()
    assert "## See it move" in text and "](anim_ts.gif)" in text
    for name, data in sec.files:
        assert (tmp_path / name).read_bytes() == data


def test_compare_animate_writes_one_side_by_side_animation(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(["compare", "--controllers", "ts,smc", "--duration", "0.5", "--dt", "1e-3",
                 "--out", str(out), "--animate", "--fps", "6"])
    assert code == 0, capsys.readouterr().err
    assert "compare.gif" in capsys.readouterr().out
    with Image.open(out / "compare.gif") as im:
        assert im.n_frames == 3  # 0.5 s at 6 fps
        assert im.width > im.height  # two panels side by side (each taller than wide)


@pytest.mark.parametrize("tail, word", [
    (["--animate", "x.avi"], "must end in"), (["--animate", "sub/x.gif"], "plain file name"),
    (["--animate", "--fps", "0"], "fps"), (["--animate", "--speed", "0"], "speed"),
])
def test_compare_animate_bad_options_fail_before_running(tmp_path, capsys, tail, word):
    out = tmp_path / "cmp"
    code = main(["compare", "--controllers", "ts", "--duration", "0.5", "--dt", "1e-3",
                 "--out", str(out), *tail])
    err = capsys.readouterr().err
    assert code == 2 and word in err and err.count("\n") == 1
    assert not out.exists()


def test_animate_command_on_a_diverged_run_stops_there(tmp_path, capsys):
    run = tmp_path / "smc"
    assert main(["simulate", "--controller", "smc", "--duration", "6", "--dt", str(DT),
                 "--record-every", "4", "--out", str(run)]) == 0
    res = pb.Result.read(run)
    assert res.status == "diverged" and res.diverged_at is not None
    capsys.readouterr()
    out = tmp_path / "smc.gif"
    assert main(["animate", str(run), "--out", str(out), "--fps", "2", "--dpi", "30"]) == 0
    text = capsys.readouterr().out
    n = math.floor(res.diverged_at * 2 + 1e-9) + 1
    assert f"{n} frames" in text and f"stops at the divergence (t = {res.diverged_at:.4g} s)" in text
    with Image.open(out) as im:
        assert im.n_frames == n
