"""`zerog check` on console layouts: names checked against the Master they drive."""

from __future__ import annotations

from zerog_fmu.commands.check import check_file

MASTER = """
diagram: m
step: 1 ms
parameters:
  K: {value: 2, tunable: true}
  n: {value: 1}
inputs: {u: 1}
outputs: {y: 1}
blocks: {g: {type: Gain, params: {K: K}}, c: {type: Constant, params: {value: n}}, t: {type: Terminator}}
connections: [u -> g.u, g.y -> y, c.y -> t.u]
"""


def test_console_layout_names_are_checked(write):
    write("m.yaml", MASTER)
    ok = write(
        "ok.yaml",
        """
        console: c
        master: m.yaml
        groups:
          - {title: gains, parameters: [K]}
        scopes:
          - {title: out, signals: [y, u]}
        """,
    )
    assert check_file(ok).errors == []
    bad = write(
        "bad.yaml",
        """
        console: c
        master: m.yaml
        groups:
          - {title: gains, parameters: [Kx, n]}
        scopes:
          - {title: out, signals: [z]}
        """,
    )
    errs = [str(d) for d in check_file(bad).errors]
    assert errs == [
        f"{bad}:4:33: error: 'Kx' is not a tunable parameter of m; did you mean 'K'?",
        f"{bad}:4:37: error: 'n' is a fixed parameter of m: the console cannot change it; "
        "declare it tunable: true in the Master, or drop it here",
        f"{bad}:6:28: error: 'z' is not an input or output of m",
    ]
