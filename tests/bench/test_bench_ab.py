"""benchmarks/ab.py, the A/B tool, and its side-by-side helpers in benchmarks/_common.py."""
from __future__ import annotations

import pytest

from _bench import bench_modules


def test_alternate_reverses_the_order_every_other_round():
    """``_common.alternate``: A B, B A, A B, so that a drift of the machine's load falls on
    both sides alike; each side gets one (wall, CPU) pair per round."""
    (C,) = bench_modules("_common")
    calls = []
    t = C.alternate({"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, 3)
    assert calls == ["a", "b", "b", "a", "a", "b"]
    assert {k: len(v) for k, v in t.items()} == {"a": 3, "b": 3}
    assert all(w >= 0.0 and c >= 0.0 for v in t.values() for w, c in v)


def test_steps_advances_by_n():
    (C,) = bench_modules("_common")

    class Sim:
        n = 0

        def step(self):
            self.n += 1

    sim = Sim()
    C.steps(sim, 4)()
    assert sim.n == 4


@pytest.mark.parametrize("argv, func", [
    (["setting", "scenes/duck_sink.toml", "/tmp/ds", "neighbor_patch"], "cmd_setting"),
    (["setting", "scenes/duck_sink.toml", "/tmp/ds", "cell_order"], "cmd_setting"),
    (["revision", "HEAD~1", "scenes/duck_sink.toml", "/tmp/ds"], "cmd_revision"),
    (["side", "scenes/duck_sink.toml", "/tmp/ds", "--threads", "2"], "cmd_side"),
    (["interface", "--threads", "1"], "cmd_interface"),
    (["formulation", "scenes/duck_sink.toml", "--set", "physics.delta_sph={}"],
     "cmd_formulation"),
])
def test_the_readme_commands_parse(argv, func):
    """Each subcommand that ``benchmarks/README.md`` names reaches its function; the
    interface study writes ``interface_cost`` unless told otherwise."""
    (AB,) = bench_modules("ab")
    args = AB.parser().parse_args(argv)
    assert args.func is getattr(AB, func)
    if argv[0] == "interface":
        assert args.name == "interface_cost" and args.out is None


def test_an_unknown_setting_is_refused():
    (AB,) = bench_modules("ab")
    with pytest.raises(SystemExit):
        AB.parser().parse_args(["setting", "scenes/duck_sink.toml", "/tmp/ds", "fastmath"])


def test_formulation_times_both_sides_and_writes_their_ratio(tmp_path):
    """``formulation`` on a small tank: both sides step, B carries the override's pass,
    and the results hold B / A."""
    import json
    from pathlib import Path

    (AB,) = bench_modules("ab")
    scene = Path(__file__).resolve().parents[2] / "scenes" / "hydrostatic_tank.toml"
    rc = AB.main(["formulation", str(scene),
                  "--set", "simulation.particle_spacing=0.04",
                  "--set", "physics.delta_sph={}",
                  "--set", 'physics.pressure.negative_pressure="allow"',
                  "--start", "0.01", "--warmup", "2", "--steps", "4", "--threads", "1",
                  "--out", str(tmp_path), "--name", "f"])
    assert rc == 0
    res = json.loads((tmp_path / "f.json").read_text())
    assert "continuity_density" in res["results"]["B"]["pass_wall_ms"]
    assert "continuity_density" not in res["results"]["A"]["pass_wall_ms"]
    assert res["ratios"]["wall"] > 0.0
