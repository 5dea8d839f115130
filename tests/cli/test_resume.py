"""Checkpoint and resume (``sphsolid run SCENE --out OUT --resume``).

A run stopped at any moment (Ctrl-C, SIGTERM, SIGKILL, or simply a shorter end_time)
and resumed from ``OUT/checkpoint.npz`` must write the same frames, bit for bit, as the
run that was never stopped, with the same run.json frame records, time-step statistics
and PVD. The scene has an emitter (particles appear during the run, so the particle
count and the emitter counters must be restored) and an elastic body hit by the jet
(rest configuration and elastic state). All runs use one Numba thread.

A checkpoint of another scene, a corrupt or truncated one, or a folder holding a run
without a checkpoint are refused with exit code 6 and one line; nothing is changed.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import meshio
import numba
import numpy as np
import pytest

from sphsolid import simulation
from sphsolid.cli import main
from sphsolid.errors import ExitCode

from _signals import stop_process

# 20 frames over 0.4 s; 144 jelly particles under a 1 m/s jet of a 9-site disc
# (about 136 water particles emitted); ~1,600 steps, about 2 s on one thread.
SCENE = """
[simulation]
end_time = 0.4
fps = 50
particle_spacing = 0.02
gravity = [0.0, 0.0, -9.81]

[container]
type = "floor"
lower = [-0.12, -0.12, 0.0]
upper = [0.12, 0.12, 0.32]

[[materials]]
name = "water"
density = 1000.0
kinematic_viscosity = 1.0e-6

[[materials]]
name = "jelly"
kind = "solid"
density = 2000.0
youngs_modulus = 2.0e5
poisson_ratio = 0.3

[[bodies]]
name = "block"
material = "jelly"
shape = "box"
lower = [-0.06, -0.06, 0.0]
upper = [0.06, 0.06, 0.08]

[[emitters]]
name = "tap"
material = "water"
center = [0.0, 0.0, 0.2]
direction = [0.0, 0.0, -1.0]
radius = 0.03
speed = 1.0
max_particles = 600

[physics.pressure]
eos = "linear"

[physics.viscosity]

[physics.artificial_viscosity]
alpha = 0.05

[physics.elasticity]
"""
N_FRAMES = 21  # frames 0..20


@pytest.fixture(autouse=True)
def restore_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    p = tmp_path_factory.mktemp("resume") / "jet_on_jelly.toml"
    p.write_text(SCENE, encoding="utf-8")
    return p


def run_cli(capsys, *argv):
    rc = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    return rc, err


@pytest.fixture(scope="module")
def reference(scene_path, tmp_path_factory):
    """The run that was never stopped."""
    out = tmp_path_factory.mktemp("reference") / "out"
    n = numba.get_num_threads()
    try:
        rc = main(["run", str(scene_path), "--out", str(out), "--quiet", "--threads", "1"])
    finally:
        numba.set_num_threads(n)
    assert rc == ExitCode.OK
    return out


def frame(out: Path, k: int):
    return meshio.read(out / "particles" / f"frame_{k:05d}.vtu")


def assert_same_run(a: Path, b: Path):
    """Every frame identical (points and every field), the same run record and PVD."""
    fa = sorted(p.name for p in (a / "particles").glob("frame_*.vtu"))
    fb = sorted(p.name for p in (b / "particles").glob("frame_*.vtu"))
    assert fa == fb and len(fa) == N_FRAMES
    for k in range(N_FRAMES):
        ma, mb = frame(a, k), frame(b, k)
        assert np.array_equal(ma.points, mb.points), k
        assert set(ma.point_data) == set(mb.point_data)
        for key in ma.point_data:
            assert np.array_equal(ma.point_data[key], mb.point_data[key]), (k, key)
    ra = json.loads((a / "run.json").read_text())
    rb = json.loads((b / "run.json").read_text())
    assert rb["status"] == "completed"
    for key in ("steps", "simulated_time", "time_step", "frames", "particles", "passes",
                "outflow"):
        assert ra[key] == rb[key], key
    assert (a / "particles.pvd").read_text() == (b / "particles.pvd").read_text()
    # no temporary file of an interrupted write is left behind
    assert not [p for p in list(b.iterdir()) + list((b / "particles").iterdir())
                if p.name.startswith(".")]
    return rb


def test_reference_run_emits_and_deforms(reference):
    """The scene exercises what a checkpoint must carry: the particle count grows, water
    runs off the jelly and out of the floor container's open sides from frame 8 on
    (outflow: removed particles) and the jelly is hit by the jet."""
    first, last = frame(reference, 0), frame(reference, N_FRAMES - 1)
    body = last.point_data["body"]
    rec = json.loads((reference / "run.json").read_text())
    outflow = [f["outflow"] for f in rec["frames"]]
    assert sum(outflow[:8]) == 0 and sum(outflow[8:15]) > 0 and rec["outflow"] > 0
    # the jet's flux rho pi R^2 v is 141 particles in 0.4 s, appended once per period
    assert len(first.points) == 144 and (body == 1).sum() + rec["outflow"] >= 130
    assert (reference / "checkpoint.npz").is_file()
    jelly0 = first.points[first.point_data["body"] == 0]
    jelly1 = last.points[body == 0]
    assert np.abs(jelly1 - jelly0).max() > 1e-4  # the jelly moved under the jet


def test_shorter_end_time_then_resume_equals_one_run(scene_path, reference, tmp_path, capsys):
    """end_time is not part of a checkpoint's fingerprint: a finished run is extended."""
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--set", "simulation.end_time=0.16")
    assert rc == ExitCode.OK, err
    assert len(list((out / "particles").glob("*.vtu"))) == 9
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.OK, err
    rec = assert_same_run(reference, out)
    assert [r["frame"] for r in rec["resumed"]] == [8]
    # resuming a finished run once more does nothing and changes nothing
    before = frame(out, N_FRAMES - 1).points
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.OK, err
    assert np.array_equal(frame(out, N_FRAMES - 1).points, before)


def test_a_run_stopped_after_outflow_began_resumes_bit_for_bit(scene_path, reference,
                                                                 tmp_path, capsys):
    """Stopped at frame 15, after particles have left through the open sides: the
    checkpoint holds fewer particles than some earlier frame, and the resumed run still
    writes the frames of the run that was never stopped."""
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--set", "simulation.end_time=0.3")
    assert rc == ExitCode.OK, err
    assert json.loads((out / "run.json").read_text())["outflow"] > 0
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.OK, err
    rec = assert_same_run(reference, out)
    assert [r["frame"] for r in rec["resumed"]] == [15]


def test_ctrl_c_between_frames_then_resume(scene_path, reference, tmp_path, capsys,
                                           monkeypatch):
    """A KeyboardInterrupt in the middle of a frame's steps (exit 130): the resumed run
    redoes that frame from the previous checkpoint."""
    out = tmp_path / "out"
    step = simulation.Simulation.step

    def interrupting(self):
        if self.steps == 700:
            raise KeyboardInterrupt
        step(self)

    monkeypatch.setattr(simulation.Simulation, "step", interrupting)
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.INTERRUPTED, err
    assert "interrupted" in err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "interrupted" and 0 < len(rec["frames"]) < N_FRAMES
    monkeypatch.setattr(simulation.Simulation, "step", step)
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.OK, err
    assert_same_run(reference, out)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL], ids=["SIGTERM", "SIGKILL"])
def test_killed_process_then_resume(scene_path, reference, tmp_path, sig):
    """A real process, stopped by a signal after a few frames, then resumed by another."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sphsolid", "run", str(scene_path), "--out", str(out),
           "--quiet", "--threads", "1"]
    def three_frames():
        pvd = out / "particles.pvd"
        return pvd.exists() and pvd.read_text().count("<DataSet") >= 3

    res = stop_process(cmd, sig, three_frames, exit_timeout=60)
    err = res.err
    if sig == signal.SIGTERM:
        assert res.returncode == ExitCode.INTERRUPTED, err
        assert "interrupted at t = " in err and "Traceback" not in err
    else:
        assert res.returncode == -signal.SIGKILL
    # every frame the PVD lists is complete and readable
    pvd = (out / "particles.pvd").read_text()
    kept = pvd.count("<DataSet")
    assert 3 <= kept < N_FRAMES
    for k in range(kept):
        assert len(frame(out, k).points) > 0
    proc = subprocess.run(cmd + ["--resume"], capture_output=True, text=True,
                          env=dict(os.environ, PYTHONWARNINGS="ignore"), timeout=300)
    assert proc.returncode == ExitCode.OK, proc.stderr
    rec = assert_same_run(reference, out)
    # the checkpoint may be one frame behind the PVD (stopped between the two writes)
    assert len(rec["resumed"]) == 1 and rec["resumed"][0]["frame"] >= kept - 2


# --------------------------------------------------------------------------- refusals
def assert_refused(capsys, argv, *fragments):
    rc, err = run_cli(capsys, *argv)
    assert rc == ExitCode.RESUME, err
    assert err.count("\n") == 1 and err.startswith("sphsolid: error: "), err
    assert "Traceback" not in err
    for f in fragments:
        assert f in err, err
    return err


@pytest.fixture
def short_run(scene_path, tmp_path, capsys):
    """A finished 3-frame run in tmp_path/out."""
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--set", "simulation.end_time=0.04")
    assert rc == ExitCode.OK, err
    return out


def snapshot(out: Path) -> dict:
    return {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}


def test_resume_with_another_scene_is_refused(scene_path, short_run, capsys):
    before = snapshot(short_run)
    for ov in ("materials[1].youngs_modulus=3.0e5", "emitters[0].speed=1.5",
               "simulation.fps=40"):
        key, value = ov.split("=")
        # the message names the key that differs and its value here
        assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume",
                                "--set", ov], "checkpoint.npz", "another scene",
                       f"{key} is {float(value)!r} here")
    assert snapshot(short_run) == before  # nothing was written


def test_the_refusal_names_the_first_key_that_differs(scene_path):
    """What the refusal says for a key added, removed or changed, and for the same keys
    with other particles (a body's mesh file edited in place)."""
    from sphsolid.checkpoint import _what_differs, fingerprinted_scene
    from sphsolid.scene import load_scene

    scene = load_scene(scene_path)
    saved = fingerprinted_scene(scene)
    assert "mesh file was edited" in _what_differs(saved, scene)
    changed = json.loads(json.dumps(saved))
    changed["simulation"]["fps"] = 12.5
    assert _what_differs(changed, scene).startswith(
        f"simulation.fps is {saved['simulation']['fps']!r} here, 12.5 in the checkpoint")
    changed = json.loads(json.dumps(saved))
    changed["bodies"][0]["extra_key"] = 1
    assert _what_differs(changed, scene) == ("bodies[0].extra_key is 1 in the checkpoint "
                                             "and unset here")
    assert "other keys" in _what_differs(None, scene)  # a checkpoint without its scene


def test_corrupt_or_truncated_checkpoint_is_refused(scene_path, short_run, capsys):
    ck = short_run / "checkpoint.npz"
    data = ck.read_bytes()
    ck.write_bytes(data[: len(data) // 2])
    assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume"],
                   str(ck), "truncated or corrupt")
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    ck.write_bytes(bytes(flipped))
    assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume"],
                   str(ck), "corrupt")
    ck.write_bytes(b"not a checkpoint")
    assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume"],
                   str(ck))


def test_checkpoint_of_an_older_format_is_refused(scene_path, short_run, capsys):
    """A format-2 checkpoint (without the particle field ``impulse``) is refused by its
    format, not called "not a sphsolid checkpoint"."""
    ck = short_run / "checkpoint.npz"
    with np.load(ck) as z:
        arrays = {k: z[k] for k in z.files if k != "state_impulse"}
    meta = json.loads(arrays["meta"].tobytes().decode())
    meta["format"] = 2
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    with open(ck, "wb") as fh:
        np.savez(fh, **arrays)
    before = snapshot(short_run)
    assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume"],
                   str(ck), "checkpoint format 2 is not this version's (3)")
    assert snapshot(short_run) == before  # nothing was written


def test_run_without_checkpoint_is_refused(scene_path, short_run, capsys):
    (short_run / "checkpoint.npz").unlink()
    assert_refused(capsys, ["run", scene_path, "--out", short_run, "--quiet", "--resume"],
                   "no checkpoint.npz")


def test_checkpoint_off_the_frame_schedule_is_refused(scene_path, tmp_path, capsys):
    """A first run whose end_time is not a whole number of frames ends on an extra frame
    that the longer run does not have."""
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--set", "simulation.end_time=0.03")
    assert rc == ExitCode.OK, err
    assert_refused(capsys, ["run", scene_path, "--out", out, "--quiet", "--resume"],
                   "not a whole number of frames")


def test_resume_into_an_empty_folder_starts_a_run(scene_path, tmp_path, capsys):
    out = tmp_path / "fresh"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume", "--set", "simulation.end_time=0.02")
    assert rc == ExitCode.OK, err
    assert len(list((out / "particles").glob("*.vtu"))) == 2


def test_resume_and_overwrite_exclude_each_other(scene_path, tmp_path):
    with pytest.raises(SystemExit) as exc:
        main(["run", str(scene_path), "--out", str(tmp_path), "--resume", "--overwrite"])
    assert exc.value.code == ExitCode.USAGE


def test_a_run_stopped_in_frame_0_resumes_as_a_fresh_run(scene_path, reference, tmp_path,
                                                         capsys, monkeypatch):
    """A stop while frame 0 is written (on a cold Numba cache that includes compiling)
    leaves particles/, scene.toml, maybe frame 0 and run.json, but no checkpoint; --resume
    then runs from the start, as the README's exit-130 row says (not exit 6, "holds a run
    but no checkpoint.npz"). A run with later frames and no checkpoint is refused:
    starting over would replace them."""
    from sphsolid import checkpoint

    real = checkpoint.write

    def stop(*a, **kw):
        raise KeyboardInterrupt

    out = tmp_path / "out"
    monkeypatch.setattr(checkpoint, "write", stop)
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.INTERRUPTED, err
    assert (out / "particles" / "frame_00000.vtu").is_file()
    assert not (out / checkpoint.NAME).exists()
    monkeypatch.setattr(checkpoint, "write", real)
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.OK, err
    assert_same_run(reference, out)
    (out / checkpoint.NAME).unlink()
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1",
                      "--resume")
    assert rc == ExitCode.RESUME and "no checkpoint.npz" in err, err


def test_a_frame_is_counted_once_its_file_is_written(scene_path, tmp_path, capsys,
                                                    monkeypatch):
    """A stop while frame 3's file is written: run.json lists frames 0-2 and the message
    says 3 frames were kept (frame 3, not yet written, is not counted)."""
    from sphsolid.io.frames import FrameWriter

    real = FrameWriter.write

    def write(self, k, *a, **kw):
        if k == 3:
            raise KeyboardInterrupt
        return real(self, k, *a, **kw)

    monkeypatch.setattr(FrameWriter, "write", write)
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--quiet", "--threads", "1")
    assert rc == ExitCode.INTERRUPTED and "3 finished frames kept" in err, err
    rec = json.loads((out / "run.json").read_text())
    assert rec["status"] == "interrupted" and [f["frame"] for f in rec["frames"]] == [0, 1, 2]


def test_resuming_with_a_frame_deleted_says_so(scene_path, tmp_path, capsys):
    """A resumed run writes only the frames after its checkpoint: one deleted before is
    named in a note, not resumed silently."""
    out = tmp_path / "out"
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--threads", "1", "--set",
                      "simulation.end_time=0.1")
    assert rc == ExitCode.OK, err
    (out / "particles" / "frame_00001.vtu").unlink()
    rc, err = run_cli(capsys, "run", scene_path, "--out", out, "--threads", "1", "--resume")
    assert rc == ExitCode.OK, err
    assert "note: frame 1 of" in err and "is missing" in err, err
