"""Campaign files: every mistake is reported where it is written (file:line:col), and the
shipped campaigns check clean."""

from __future__ import annotations

import functools
from pathlib import Path

import pytest

from zerog_fmu.campaign.check import check_campaign, check_campaign_file

HERE = Path(__file__).resolve().parent
LAG = HERE / "lag.yaml"
SHIPPED = sorted((HERE.parents[1] / "diagrams" / "campaigns").glob("*.yaml"))


def errors(path: Path) -> list[str]:
    return [str(d) for d in check_campaign_file(path).errors]


def test_structure_errors_are_located(write):
    path = write(
        "bad.yaml",
        f"""
        campaign: bad
        run:
          diagram: {LAG}
          duration: 2 parsecs
          backend: runtime
        space:
          gird: {{}}
          sample:
            method: lhs
            count: 4
            parameters:
              growth: {{uniform: [2, 1]}}
        figures:
          y_final: {{signal: y, reduce: finale}}
          both: {{signal: y, metric: emulation_error}}
        report:
          worst: {{figure: y_fin}}
        """,
    )
    found = errors(path)
    f = str(path)
    assert found == [
        f"{f}:4:13: error: cannot read run.duration '2 parsecs'; write e.g. 0.001, '1 ms', '250 us' or '2 min' "
        "(units: s, ms, us, µs, ns, min, h)",
        f"{f}:5:3: error: run.backend is an experiment option, not a diagram's",
        f"{f}:7:3: error: unknown key 'gird' in space; did you mean 'grid'?",
        f"{f}:9:5: error: space.sample needs 'seed:' (samples are reproducible); add e.g. seed: 1",
        f"{f}:12:25: error: space.sample.parameters.growth.uniform: low must be below high, got [2, 1]",
        f"{f}:14:32: error: figures.y_final.reduce: unknown reduce 'finale'; did you mean 'final'?",
        f"{f}:15:9: error: figures.both needs exactly one of 'metric:' or 'signal:'",
        f"{f}:17:3: error: no figure named 'y_fin'; did you mean 'y_final'?",
    ]


def test_model_errors_are_located(write):
    path = write(
        "bad.yaml",
        f"""
        campaign: bad
        run:
          diagram: {LAG}
          duration: 2 s
          set:
            growth: 1 / (k - 1)
        space:
          grid:
            tau: {{values: [0.1, 50], unit: s}}
            taux: [1, 2]
            gain: {{values: [1, 2], unit: kg}}
            k: [2, 1]
        figures:
          y_final: {{signal: y, reduce: final}}
          w: {{signal: w, reduce: rms}}
          second: {{signal: "y[2]", reduce: max}}
        report:
          tables: [{{rows: tau, columns: gian, figure: y_final}}]
        """,
    )
    f = str(path)
    assert errors(path) == [
        f"{f}:18:12: error: report table: 'gian' is not swept by the space; did you mean 'gain'?",
        f"{f}:15:6: error: figure 'w': 'w' is not an output of the diagram",
        f"{f}:16:11: error: figure 'second': index 2 of [2] is outside 1..1 of y; indices count from 1 and "
        "ranges include both ends: [1:3] is elements 1, 2 and 3",
        f"{f}:10:12: error: 'taux' is neither a parameter of lag.yaml nor a variable used in run.set; did you mean 'tau'?",
        f"{f}:11:11: error: gain: unit 'kg' does not convert to the model's unit ('m')",
        f"{f}:6:13: error: run.set.growth at point 2 (tau=0.1, taux=1, gain=1, k=1): division by zero in '1 / (k - 1)'",
        f"{f}:9:25: error: tau = 50 is above its maximum 10 (point 9: tau=50, taux=1, gain=1, k=2)",
        f"{f}:1:1: error: 14 more wrong value(s) at other points of the space, as reported above",
    ]


def test_yaml_syntax_and_missing_sections(write, tmp_path):
    tmp = tmp_path
    broken = write("broken.yaml", "campaign: x\nrun: [\n")
    assert errors(broken)[0].startswith(f"{broken}:3:1: error: YAML syntax")
    empty = write("empty.yaml", "campaign: x\n")
    assert errors(write("d.yaml", "diagram: d\n")) == [
        f"{tmp}/d.yaml:1:1: error: this is a diagram file, not a campaign: a campaign file starts with 'campaign: NAME'"
    ]
    assert errors(empty) == [
        f"{empty}:1:1: error: the campaign needs 'run:'",
        f"{empty}:1:1: error: the campaign needs 'figures:'",
    ]


def test_units_convert_to_the_models(write):
    """A value written in another unit of the same dimension is converted: 200 ms is tau = 0.2 s."""
    path = write(
        "ms.yaml",
        f"""
        campaign: ms
        run: {{diagram: {LAG}, duration: 1 s}}
        space:
          grid:
            tau: {{values: [200, 500], unit: ms}}
        figures:
          y: {{signal: y, reduce: final}}
        """,
    )
    diag, checked = check_campaign(path)
    assert not diag.errors and checked is not None
    assert [r.parameters["tau"] for r in checked.runs] == [pytest.approx(0.2), pytest.approx(0.5)]
    assert [r.point["tau"] for r in checked.runs] == [200, 500]


@functools.cache
def shipped(path: Path):
    """The check of a shipped campaign, once per test session (it compiles the experiments)."""
    return check_campaign(path)


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_campaigns_check_clean(path):
    diag, checked = shipped(path)
    assert not diag.errors, "\n".join(map(str, diag.errors))
    assert checked is not None and checked.runs


def test_the_robustness_table_is_the_issues():
    """Satellite masses 50, 150, 300, 1000 kg x push scales 0.5, 1, 2, 3 x both scenarios x three
    push directions, 300 s each; a direction turns the scenario's pushes, keeping their sizes."""
    import numpy as np

    _, checked = shipped(HERE.parents[1] / "diagrams" / "campaigns" / "robustness.yaml")
    assert checked is not None and len(checked.runs) == 4 * 4 * 2 * 3
    assert checked.campaign.run.duration == 300
    masses = {r.parameters["master.satellite_mass"] for r in checked.runs}
    assert masses == {50, 150, 300, 1000}
    turns = {"xyz": [0, 1, 2], "zxy": [2, 0, 1], "yzx": [1, 2, 0]}  # (direction @ v)[i] = v[turn[i]]
    for r in checked.runs:
        params = checked.target.params[r.scenario]
        scale, turn = r.point["push_scale"], turns[r.point["direction"]]
        for name in ("scenario.force", "scenario.moment"):
            assert r.parameters[name] == pytest.approx(scale * params[name].default[turn])
        combined = params["scenario.combined"].default
        assert r.parameters["scenario.combined"] == pytest.approx(
            scale * np.concatenate([combined[:3][turn], combined[3:][turn]])
        )
    assert {r.scenario for r in checked.runs} == {"impulsive", "smooth"}
    assert checked.campaign.run.timeout == 20 * 60
    figures = {f.name: f.metric or f.signal for f in checked.campaign.figures}
    for metric in (
        "emulation_error_linear",
        "emulation_error_angular",
        "attitude_error_end_deg",
        "position_error_end_m",
        "velocity_tracking_error",
        "torque_tracking_error",
        "last_60_s.torque_tracking_error",
        "valve_reversals_per_s",
        "estimates_at_bound",
        "joint_limit_margin_deg",
    ):
        assert metric in figures.values(), metric
    guard = [f for f in checked.campaign.figures if f.signal and f.signal.startswith("guard_")]
    assert guard and all(f.optional for f in guard)
    assert len(checked.campaign.report.goals) == 10 and checked.campaign.report.ended_by is not None


def test_zerog_check_checks_campaign_files(write):
    import subprocess
    import sys

    bad = write(
        "bad.yaml",
        f"campaign: bad\nrun: {{diagram: {LAG}, duration: 1 s}}\nfigures:\n  y: {{signal: w, reduce: final}}\n",
    )
    out = subprocess.run(
        [sys.executable, "-m", "zerog_fmu.cli", "check", str(bad), str(HERE / "lag_grid.yaml")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 1
    assert out.stdout.splitlines() == [
        f"{bad}:4:6: error: figure 'y': 'w' is not an output of the diagram",
        f"{HERE / 'lag_grid.yaml'}: ok",
    ]


def test_timeouts_goals_bases_and_optional_figures_are_checked_where_written(write):
    path = write(
        "bad.yaml",
        f"""
        campaign: bad
        base: nowhere.yaml
        run: {{diagram: {LAG}, duration: 2 s, timeout: -1 s}}
        figures:
          y_final: {{signal: y, reduce: final, optional: maybe}}
          later: {{signal: guard, reduce: final, optional: true}}
        report:
          goals: ["y_final < ", "y_fin <= 1"]
          ended_by: {{label: the end}}
        """,
    )
    f = str(path)
    timeout_col = path.read_text().splitlines()[2].index("-1 s") + 1
    diag, _ = check_campaign(path)
    assert [str(d) for d in diag.errors] == [
        f"{f}:2:7: error: base: 'nowhere.yaml' is not another campaign file; the path is relative to {f}",
        f"{f}:3:{timeout_col}: error: run.timeout must be positive, got '-1 s'",
        f"{f}:5:49: error: figures.y_final.optional is true or false, got 'maybe'",
        f"{f}:8:11: error: cannot read constraint 'y_final < ': invalid syntax; write 'EXPRESSION <= LIMIT' or "
        "'EXPRESSION >= LIMIT' over the figures",
        f"{f}:9:13: error: report.ended_by needs 'when:', e.g. 'guard_step >= 0'",
        f"{f}:8:25: error: no figure named 'y_fin'; did you mean 'y_final'?",
    ]


def test_the_noise_seed_study_runs_each_scenario_at_the_shipped_settings_over_eight_seeds():
    _, checked = shipped(HERE.parents[1] / "diagrams" / "campaigns" / "noise_seeds.yaml")
    assert checked is not None and len(checked.runs) == 2 * 8
    assert checked.campaign.run.duration == 300
    seeds = {(r.scenario, r.parameters["plant.noise_seed"]) for r in checked.runs}
    assert seeds == {(s, n) for s in ("impulsive", "smooth") for n in range(1, 9)}
    for r in checked.runs:  # the nominal pushes, the 150 kg satellite
        params = checked.target.params[r.scenario]
        assert r.parameters["master.satellite_mass"] == 150
        assert r.parameters["scenario.force"] == pytest.approx(params["scenario.force"].default)
