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
