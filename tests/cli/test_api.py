"""The Python interface (sphsolid/api.py): load a scene, run it with a call per frame, and
read its frames back; what it hands the callback is what the frame files hold."""
from __future__ import annotations

from pathlib import Path

import numba
import numpy as np
import pytest

from sphsolid import api
from sphsolid.errors import ExitCode, OutputError
from sphsolid.scene import SceneError

SCENE = Path(__file__).resolve().parents[2] / "scenes" / "submerged_sphere.toml"
SETS = ["simulation.end_time=0.1", "simulation.particle_spacing=0.02"]


@pytest.fixture(autouse=True)
def keep_threads():
    n = numba.get_num_threads()
    yield
    numba.set_num_threads(n)


def test_run_calls_back_each_frame_and_read_frames_reads_them(tmp_path):
    seen = []
    rec = api.run(SCENE, tmp_path / "out", set=SETS, threads=1, on_frame=seen.append)
    assert rec["status"] == "completed"
    assert [f.index for f in seen] == [f["frame"] for f in rec["frames"]] == [0, 1, 2]
    back = list(api.read_frames(tmp_path / "out"))
    assert [f.index for f in back] == [0, 1, 2]
    for live, file in zip(seen, back):
        assert live.time == pytest.approx(file.time, abs=1e-9)
        np.testing.assert_array_equal(live.id, file.id)
        np.testing.assert_array_equal(live.kind, file.kind)
        # the files hold float32
        np.testing.assert_allclose(live.x, file.x, rtol=0, atol=1e-6)
        np.testing.assert_allclose(live.v, file.v, rtol=1e-6, atol=1e-6)
    solid = back[-1].kind == 1
    assert back[-1].x[solid, 2].mean() < back[0].x[solid, 2].mean()  # the sphere sinks


def test_errors_are_the_command_s(tmp_path):
    with pytest.raises(SceneError) as exc:
        api.load_scene(SCENE, set=["simulation.fps=-1"])
    assert exc.value.code == ExitCode.SCENE and "simulation.fps" in str(exc.value)
    api.run(SCENE, tmp_path / "out", set=SETS, threads=1)
    with pytest.raises(OutputError) as exc:  # OUT holds a run already
        api.run(SCENE, tmp_path / "out", set=SETS, threads=1)
    assert exc.value.code == ExitCode.OUTPUT
    with pytest.raises(OutputError):
        list(api.read_frames(tmp_path / "nothing"))


def test_simulation_steps_as_run_does_and_restores_a_checkpoint(tmp_path):
    numba.set_num_threads(1)
    rec = api.run(SCENE, tmp_path / "out", set=SETS, threads=1)
    frames = list(api.read_frames(tmp_path / "out"))
    sim = api.simulation(SCENE, SETS)
    times = api.frame_times(sim.scene)
    assert times == pytest.approx([f["time"] for f in rec["frames"]], abs=1e-12)
    sim.advance_to(times[1])
    s = sim.state
    order = s.id_order()
    # the same steps as the run's: frame 1 as written (float32)
    np.testing.assert_allclose(s.x[s.moving][order], frames[1].x, rtol=0, atol=1e-6)
    assert sim.steps == rec["frames"][1]["step"]
    # from the run's checkpoint (its last frame): the state it wrote, then plain steps
    back = api.simulation(SCENE, SETS, checkpoint=tmp_path / "out")
    assert back.t == pytest.approx(times[-1], abs=1e-12)
    b = back.state
    np.testing.assert_allclose(b.x[b.moving][b.id_order()], frames[-1].x, rtol=0, atol=1e-6)
    assert back.t_next_frame > back.t + 0.5
    t0 = back.t
    back.step()
    assert back.t > t0 and np.all(np.isfinite(b.x))


def test_simulation_unfused_is_the_same_physics():
    """fuse=False splits the fused pressure + artificial-viscosity pass: the same forces
    (sums in another order: round-off)."""
    numba.set_num_threads(1)
    a = api.simulation(SCENE, SETS)
    b = api.simulation(SCENE, SETS, fuse=False)
    assert len(b.passes) > len(a.passes)
    for sim in (a, b):
        sim.t_next_frame = 1.0
        for _ in range(20):
            sim.step()
    np.testing.assert_allclose(a.state.x, b.state.x, rtol=0, atol=1e-9)
    with pytest.raises(TypeError):
        api.simulation(a.scene, SETS)  # overrides go with a path


def test_estimate_is_validate_s(tmp_path, capsys):
    est = api.estimate(SCENE, SETS, threads=1)
    assert est.seconds > 0 and est.steps > 0 and est.threads == 1
    assert est.seconds == pytest.approx(est.particle_steps * est.cost, rel=1e-9)
