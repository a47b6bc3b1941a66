"""fishjax.plot: recorded swims drawn as top-down animations, their writers, the fish loops'
``record_shape`` record on both backends, the registered experiment swims and ``fishjax
animate``. Short swims and few frames: the file runs in well under 30 s."""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

import fishjax
import fishjax.plot as fplot
from fishjax import experiments, robots
from fishjax.cli import main
from fishjax.control.signals import Sinusoid
from fishjax.physics import aquatic as aq

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def fake_record(n=12, segments=3, dt=0.04, waypoints=False):
    """A fish loop's record (record_shape=True) of a fish swimming +x with a travelling wave."""
    t = np.arange(n) * dt
    phase = 2 * np.pi * 1.5 * t
    joints = 0.3 * np.sin(phase[:, None] - np.arange(segments)[None] * 0.8)
    pose = np.stack([0.1 * t, 0.01 * np.sin(phase), 0.05 * np.sin(phase)], -1)
    rec = dict(t=t, pose=pose, joints=joints, command=0.3 * np.sin(phase), x=pose[:, 0], y=pose[:, 1], psi=pose[:, 2])
    if waypoints:
        rec.update(speed=np.full(n, 0.1), frequency=np.full(n, 1.5), target=(t > t[n // 2]).astype(np.int32))
    return rec


def animate(s, **kw):
    """``fplot.swim``, inspected here rather than saved (so matplotlib does not warn that
    it was never rendered)."""
    anim = fplot.swim(s, **kw)
    anim._draw_was_started = True
    return anim


def gid(anim, name, axis=0):
    """The artist of ``anim``'s figure (panel ``axis``: 0 close-up, 1 course) with gid ``name``."""
    ax = anim._fig.axes[axis]
    found = [a for a in ax.get_children() if a.get_gid() == name]
    assert found, f"no artist {name!r}"
    return found[0]


@pytest.fixture(scope="module")
def fish_swim():
    return fplot.fish_swim(fake_record(), robots.servo_prototype(3), title="a test swim")


def test_frames_differ_where_the_fin_is(fish_swim):
    anim = animate(fish_swim)
    assert anim.frame_indices == list(range(12)) and anim.fps == pytest.approx(25.0)
    fin, path, body = gid(anim, "fin"), gid(anim, "path"), gid(anim, "body")
    anim.draw_frame(2)
    fin2, path2, body2 = [s.copy() for s in fin.get_segments()], len(path.get_xdata()), body.get_xy().copy()
    anim.draw_frame(5)
    fin5, path5 = fin.get_segments(), len(path.get_xdata())
    assert len(fin5) == 3  # one line per segment
    bend = lambda segs: segs[-1][1] - segs[0][0]  # tip relative to the hinge (cm)
    assert not np.allclose(bend(fin2), bend(fin5), atol=1e-2)
    assert path5 > path2 == 3  # the path so far grows
    assert not np.allclose(body2, body.get_xy())
    # the first segment starts at the hinge, half the body length behind the centre (cm)
    x, y, psi = fish_swim.pose[5]
    a = 100 * float(robots.servo_prototype(3).body.hinge_offset)
    assert np.allclose(fin5[0][0], [100 * x - a * math.cos(psi), 100 * y - a * math.sin(psi)], atol=1e-9)


def test_damage_changes_the_fin_and_shows_the_event():
    before, after = robots.mfac_fish(3), robots.mfac_fish(3, length=0.052, min_aspect=0.0)
    s = fplot.fish_swim(fake_record(), before, fish_after=after, switch_time=0.2, events=((0.2, "fin cut"),))
    anim = animate(s)
    fin = gid(anim, "fin")
    length = lambda: sum(np.hypot(*(seg[1] - seg[0])) for seg in fin.get_segments())
    anim.draw_frame(1)
    assert length() == pytest.approx(7.6, rel=1e-6)  # cm
    assert "fin cut" not in anim._fig.axes[1].texts[0].get_text()
    anim.draw_frame(8)
    assert length() == pytest.approx(5.2, rel=1e-6)
    assert "fin cut" in anim._fig.axes[1].texts[0].get_text()


def test_waypoints_drawn_and_reached():
    course = np.array([[0.05, 0.0], [0.1, 0.02]])
    s = fplot.fish_swim(fake_record(waypoints=True), robots.chapter7_fish(), waypoints=course)
    anim = animate(s)
    marks = gid(anim, "waypoints", axis=1)
    assert np.allclose(marks.get_offsets(), 100 * course)
    anim.draw_frame(0)
    assert np.allclose(marks.get_edgecolor()[:, :3], 0.0)  # none reached yet: black
    anim.draw_frame(11)
    assert not np.allclose(marks.get_edgecolor()[:, :3], 0.0)
    assert "tail" in [label for label, _, _ in s.signals]


def test_aquatic_shape_flippers_turn():
    n = 6
    t = np.arange(n) * 0.1
    s = fplot.Swim(t, np.stack([0.05 * t, 0 * t, 0 * t], -1),
                   fplot.AquaticShape(np.stack([2 * t, np.pi - 2 * t], -1), 0.3 * np.sin(t), aq.Morphology()))
    anim = animate(s)
    left = gid(anim, "left flipper")
    anim.draw_frame(0)
    xy0 = left.get_xy().copy()
    assert np.ptp(xy0[:, 1]) == pytest.approx(8.0, abs=0.1)  # cm: the blade's span, flat and outward
    anim.draw_frame(5)
    span, chord = 8.0 * math.cos(1.0), 2.0 * math.cos(aq.FLIPPER_PITCH) * math.sin(1.0)  # cm, turned by 1 rad
    assert np.ptp(left.get_xy()[:, 1]) == pytest.approx(span + chord)  # shorter seen from above


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_record_shape_on_both_backends():
    """The fish's shape is recorded by the C kernel and by JAX alike; asking for it changes no metric."""
    fish, ctrl = robots.servo_prototype(2), Sinusoid(math.radians(30.0), 2.0)
    recs = {}
    for backend in ("cpu-kernel", "jax"):
        plain = fishjax.evaluate(fish, ctrl, 0.2, record_dt=0.02, backend=backend)
        shaped = fishjax.evaluate(fish, ctrl, 0.2, record_dt=0.02, backend=backend, record_shape=True)
        for k in plain:
            if k != "record":
                assert np.array_equal(plain[k], shaped[k], equal_nan=True), (backend, k)
        for k, v in plain["record"].items():
            assert np.array_equal(v, shaped["record"][k]), (backend, k)
        rec = shaped["record"]
        assert rec["pose"].shape == (10, 3) and rec["joints"].shape == (10, 2)
        assert np.array_equal(rec["pose"][:, 0], rec["x"]) and np.array_equal(rec["joints"][:, 0], rec["hinge"])
        recs[backend] = rec
    for k in ("pose", "joints", "command"):
        np.testing.assert_allclose(recs["cpu-kernel"][k], recs["jax"][k], atol=1e-5)
    assert np.ptp(recs["jax"]["joints"][:, 1]) > 1e-3  # the fin bends


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_closed_loops_record_shape():
    """``track`` and ``follow`` record the shape on the C kernel, their outputs unchanged (the
    JAX path runs the same ``sample``; its parity with the kernel is the open loop's test
    above and tests/test_kernel.py's)."""
    from fishjax.control import closed_loop, mimo
    from fishjax.control.mfac import MFACParams, mfac_init

    p = MFACParams.typical()
    pid = mimo.pid_pair(k_p=(10.0, 1.0), k_i=(5.0, 0.0), k_d=(0.0, 0.5))
    runs = dict(
        track=lambda **kw: fishjax.track(robots.mfac_fish(1), p, mfac_init(jax.random.key(0), p), None, 0.1,
                                         reference_args=0.1, dt=2e-3, record_dt=0.02, **kw),
        follow=lambda **kw: fishjax.follow(robots.chapter7_fish(n_segments=1), pid, closed_loop.mimo_init("pid", pid), [(0.3, 0.1)], 0.1,
                                           kind="pid", record_dt=0.02, **kw))
    for name, run in runs.items():
        plain, shaped = run(backend="cpu-kernel"), run(backend="cpu-kernel", record_shape=True)
        for k, v in jax.tree_util.tree_leaves_with_path(plain):
            assert np.array_equal(v, _at(shaped, k), equal_nan=True), (name, k)
        rec = shaped["record"]
        assert rec["pose"].shape == (5, 3) and rec["joints"].shape == (5, 1) and rec["command"].shape == (5,)
        assert np.ptp(rec["joints"][:, 0]) > 0 and np.ptp(rec["pose"][:, 0]) > 0


def _at(tree, path):
    """The leaf of ``tree`` at a ``jax.tree_util`` key path."""
    for key in path:
        tree = tree[key.key]
    return tree


def test_gif_and_html_written(fish_swim, tmp_path):
    anim = animate(fish_swim, stop=0.2)
    gif = fplot.save_animation(anim, tmp_path / "swim.gif")
    assert gif.stat().st_size > 1000
    with Image.open(gif) as im:
        assert im.n_frames == 6
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
        im.seek(5)
        assert (np.asarray(im.convert("RGB")) != first).any()
    html = fplot.save_animation(anim, tmp_path / "swim.html")
    text = html.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.count("data:image/png;base64") == 6
    assert "http" not in text  # self-contained: no CDN
    if shutil.which("ffmpeg"):
        assert fplot.save_animation(anim, tmp_path / "swim.mp4").stat().st_size > 1000


def test_bad_input_named(fish_swim, tmp_path):
    anim = animate(fish_swim)
    with pytest.raises(ValueError, match=r"\.gif, \.mp4, \.html"):
        fplot.save_animation(anim, tmp_path / "swim.avi")
    with pytest.raises(ValueError, match="start must lie in"):
        fplot.swim(fish_swim, start=5.0)
    with pytest.raises(ValueError, match="playback must be"):
        fplot.swim(fish_swim, playback=0.0)
    with pytest.raises(ValueError, match="record_shape=True"):
        fplot.fish_swim(fishjax_record_without_shape(), robots.servo_prototype(3))
    batch = {k: np.stack([v, v]) for k, v in fake_record().items()}
    with pytest.raises(ValueError, match="member= 0..1"):
        fplot.fish_swim(batch, robots.servo_prototype(3))
    assert fplot.fish_swim(batch, robots.servo_prototype(3), member=1).t.shape == (12,)
    if not shutil.which("ffmpeg"):
        with pytest.raises(RuntimeError, match="ffmpeg.*gif"):
            fplot.check_output("swim.mp4")


def fishjax_record_without_shape():
    rec = fake_record()
    return {k: rec[k] for k in ("t", "x", "y", "psi", "command")}


def test_html_page_renders_in_chromium(fish_swim, tmp_path):
    if not os.path.exists(CHROMIUM):
        pytest.skip(f"{CHROMIUM} not found (Debian: apt-get install chromium)")
    page = fplot.save_animation(animate(fish_swim, stop=0.12), tmp_path / "swim.html")
    shot = tmp_path / "shot.png"
    subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
                    "--window-size=800,420", "--virtual-time-budget=3000", page.as_uri()],
                   capture_output=True, timeout=90, check=False)
    assert shot.exists(), "chromium wrote no screenshot"
    rgb = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    body = np.array([int(fplot.BODY_COLOUR[i:i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(rgb - body).sum(-1) < 30).sum() > 500  # the fish's body, in pixels
    assert rgb.std() > 10  # not a blank page


def test_experiment_swims_registered():
    assert {"3.10", "6.7", "X.1", "7.7"} <= set(experiments.swim_ids())
    with pytest.raises(KeyError, match="registers no swim"):
        experiments.recorded_swim("3.1", "docs/results/3.1")
    with pytest.raises(FileNotFoundError, match="data.npz"):
        experiments.recorded_swim("3.10", "no/such/dir")


def test_aquatic_swim_of_7_7(tmp_path):
    """7.7's swim: the damaged robot on its first test action, from the run's own data."""
    d = tmp_path / "7.7"
    d.mkdir()
    angles, heading = np.array([[0.3, 2.0]]), np.array([0.5])
    np.savez(d / "data.npz", test_actions=np.full((1, 4), 0.8), test_angles=angles, test_headings=heading)
    (d / "summary.json").write_text(json.dumps(dict(config=dict(dt=0.02, backend="jax"))))
    s = experiments.recorded_swim("7.7", d, duration=0.2, record_dt=0.04)
    assert s.t.shape == (6,) and s.pose[0, 2] == pytest.approx(0.5)
    assert np.allclose(s.shape.flippers[0], angles[0]) and s.shape.morph.left_flipper_length == pytest.approx(0.04)
    assert np.ptp(s.shape.flippers[:, 0]) > 0.1  # the flippers turn
    anim = animate(s)
    anim.draw_frame(5)
    assert gid(anim, "left flipper") is not None


def test_cli_animate(tmp_path, capsys):
    assert main(["animate", "no-such", "--out", str(tmp_path / "a.gif")]) == 2
    assert "prototype" in capsys.readouterr().err
    assert main(["animate", "prototype", "--out", str(tmp_path / "a.avi")]) == 2
    assert ".html" in capsys.readouterr().err
    assert main(["animate", "prototype", "--out", str(tmp_path / "a.gif"), "--record-dt", "-1"]) == 2
    out = tmp_path / "p.gif"
    assert main(["animate", "prototype", "--out", str(out), "--duration", "0.2", "--record-dt", "0.04"]) == 0
    with Image.open(out) as im:
        assert im.n_frames == 5
    assert Path(capsys.readouterr().out.strip()) == out


def test_designs_listed():
    assert set(fplot.DESIGNS) >= {"prototype", "aquatic"}
    with pytest.raises(KeyError, match="designs: prototype"):
        fplot.design("no-such")
    assert jnp.ndim(jax.numpy.zeros(())) == 0  # jax imported for the backends above
