"""The ``teleteach`` command line: help everywhere, clear errors, the demo end to end."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from teleteach.cli import app

runner = CliRunner()


@pytest.mark.parametrize("command", [[], ["student"], ["teacher"], ["demo"], ["bench"]])
def test_help_everywhere(command):
    result = runner.invoke(app, [*command, "--help"])
    assert result.exit_code == 0, result.output
    assert "Usage" in result.output


@pytest.mark.parametrize("command", ["student", "teacher", "demo", "experiment"])
def test_config_help_names_the_tables_it_reads(command):
    # rich reads "[student]" as markup and drops it unless escaped
    result = runner.invoke(app, [command, "--help"])
    text = " ".join(result.output.replace("│", " ").split())
    assert "[student], [teacher], [loop], [zenoh], [dashboard] tables" in text, text


def test_bad_scenario_file_names_the_file_and_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'name = "x"\ncenter = [0.45, 0.0]\n[[skill]]\nname = "S1"\nomega = -2.0\n'
        "demo = 5.0\nhands_off = 1.0\nx = {}\ny = {}\nfz = {}\n"
    )
    result = runner.invoke(app, ["teacher", "--scenario", str(bad), "--listen", "tcp/127.0.0.1:1"])
    assert result.exit_code == 2
    assert "bad.toml" in result.output and "skill[0].omega" in result.output


def test_bad_config_file_names_the_file_and_the_field(tmp_path):
    bad = tmp_path / "cfg.toml"
    bad.write_text("[student]\neta = 1.5\n")
    result = runner.invoke(app, ["student", "--config", str(bad), "--listen", "tcp/127.0.0.1:1"])
    assert result.exit_code == 2
    assert "cfg.toml" in result.output and "eta" in result.output
    bad.write_text("[student.teleop]\nstiffness = 10.0\n")
    result = runner.invoke(app, ["student", "--config", str(bad), "--listen", "tcp/127.0.0.1:1"])
    assert result.exit_code == 2
    assert "teleop.stiffness" in result.output and "k_n_m" in result.output


def test_bad_override_and_bad_endpoint_are_refused():
    result = runner.invoke(app, ["student", "--set", "teleop.k_n_m=-5", "--listen", "tcp/x:1"])
    assert result.exit_code == 2 and "k_n_m" in result.output
    result = runner.invoke(app, ["student", "--listen", "not-an-endpoint"])
    assert result.exit_code == 2 and "not-an-endpoint" in result.output


def test_station_whose_peer_never_comes_exits_non_zero(tmp_path):
    from common.netutil import free_tcp_port, loopback_endpoint

    result = runner.invoke(
        app,
        [
            "student",
            "--listen",
            loopback_endpoint(free_tcp_port()),
            "--wait-peer",
            "0.5",
            "--session",
            "lonely",
        ],
    )
    assert result.exit_code == 2
    assert "no teacher appeared" in result.output


def run_cli(*args, timeout=180):
    return subprocess.run(
        [sys.executable, "-m", "teleteach", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.mark.integration
def test_demo_runs_two_processes_and_writes_results(tmp_path):
    out = tmp_path / "demo"
    result = run_cli("demo", "--duration", "4", "--out", str(out))
    assert result.returncode == 0, result.stderr + result.stdout
    results = json.loads((out / "results.json").read_text())
    for key in (
        "scenario",
        "transport",
        "seed",
        "netem",
        "tdpa",
        "skills",
        "passivity",
        "network",
        "loop",
        "wall_s",
        "sim_s",
    ):
        assert key in results
    assert results["scenario"] == "paper" and results["transport"] == "zenoh"
    assert [s["name"] for s in results["skills"]] == ["S1", "S2", "S3", "S4", "S5"]
    net = results["network"]
    assert net["sent"] > 7000 and net["rejected"] == 0 and net["received"] > 0.95 * net["sent"]
    assert results["loop"]["ticks"] == pytest.approx(8000, rel=0.01)
    assert results["teleop"]["xy_rmse_m"] < 5e-3
    assert not results["passivity"]["diverged"]
    assert "SR–TR x-y tracking RMSE" in result.stdout  # the summary table


@pytest.mark.integration
def test_demo_exits_non_zero_with_the_reason_when_a_station_dies(tmp_path):
    cfg = tmp_path / "cfg.toml"
    cfg.write_text("[student]\ntrace_hz = 0.0\n")  # only the student refuses it
    result = run_cli("demo", "--duration", "3", "--out", str(tmp_path / "d"), "--config", str(cfg))
    assert result.returncode != 0
    text = result.stdout + result.stderr
    assert "student station exited" in text and "trace_hz" in text


def test_experiment_writes_results_per_run_and_a_summary(tmp_path):
    out = tmp_path / "exp"
    result = run_cli(
        "experiment", "--transport", "inproc", "--seeds", "2", "--duration", "2", "--out", str(out)
    )
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert [r["seed"] for r in rows] == ["0", "1"]
    for seed in (0, 1):
        res = json.loads((out / f"inproc-none-tdpa-off-seed{seed}" / "results.json").read_text())
        assert res["seed"] == seed and res["transport"] == "inproc"
        assert res["sim_s"] == pytest.approx(2.0, abs=0.01)
        assert [s["name"] for s in res["skills"]] == ["S1", "S2", "S3", "S4", "S5"]
        assert not any(s["learned"] for s in res["skills"])  # 2 s: nothing can be learned yet
    assert "cycles" in result.stdout  # the per-skill table


def test_experiment_refuses_an_unknown_transport(tmp_path):
    result = runner.invoke(
        app, ["experiment", "--transport", "carrier-pigeon", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "inproc or zenoh" in result.output


def test_experiment_sweeps_profiles_and_tdpa_in_parallel_and_resumes(tmp_path):
    """Two profiles × TDPA on/off, two at a time: a results.json per run, one summary row per
    run with its profile, the plots; run again, nothing is redone."""
    out = tmp_path / "sweep"
    args = (
        "experiment",
        "--duration",
        "1",
        "--out",
        str(out),
        "--jobs",
        "2",
        "--tdpa",
        "both",
        "--netem",
        "none",
        "--netem",
        "delay=20ms,loss=10%",
    )
    result = run_cli(*args, timeout=600)
    assert result.returncode == 0, result.stderr
    rows = list(csv.DictReader((out / "summary.csv").open()))
    assert sorted((r["profile"], r["tdpa"]) for r in rows) == [
        ("delay=20ms,loss=10%", "False"),
        ("delay=20ms,loss=10%", "True"),
        ("none", "False"),
        ("none", "True"),
    ]
    impaired = [r for r in rows if r["profile"] != "none"]
    for r in impaired:
        assert float(r["delay_ms"]) == 20.0 and float(r["loss"]) == pytest.approx(0.1)
        assert int(r["lost"]) > 0 and float(r["mean_delay_ms"]) > 20.0
    run_dir = out / "inproc-delay=20ms_loss=10pct-tdpa-on-seed0"
    res = json.loads((run_dir / "results.json").read_text())
    assert res["tdpa"] is True and res["netem"]["label"] == "delay=20ms,loss=10%"
    assert res["network"]["impairment"]["to_student"]["loss_rate"] == pytest.approx(0.1, abs=0.03)
    assert res["passivity"]["min_channel_energy_j"] is not None
    assert (out / "sweep_delay.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    stamp = (run_dir / "results.json").stat().st_mtime_ns
    again = run_cli(*args, timeout=600)
    assert again.returncode == 0, again.stderr
    assert "4 of 4 runs already done" in again.stderr
    assert (run_dir / "results.json").stat().st_mtime_ns == stamp


@pytest.mark.parametrize(
    "spec, field",
    [
        ("delay=-5ms", "delay"),
        ("loss=150%", "loss"),
        ("latency=5ms", "latency"),
        ("delay=5parsecs", "delay"),
    ],
)
def test_bad_netem_specs_are_refused_naming_the_field(tmp_path, spec, field):
    for cmd in (("experiment", "--out", str(tmp_path)), ("demo", "--out", str(tmp_path / "d"))):
        result = runner.invoke(app, [*cmd, "--netem", spec, "--duration", "1"])
        assert result.exit_code == 2, (cmd, result.output)
        assert "error:" in result.output and field in result.output


@pytest.mark.parametrize("mode", ["bogus", "save:", "save:run.txt"])
def test_bad_rerun_modes_are_refused(tmp_path, mode):
    result = runner.invoke(
        app, ["demo", "--out", str(tmp_path / "d"), "--duration", "1", "--rerun", mode]
    )
    assert result.exit_code == 2, result.output
    assert "--rerun" in result.output


def test_experiment_logs_each_run_to_a_dashboard_beside_its_results(tmp_path):
    out = tmp_path / "exp"
    result = run_cli("experiment", "--duration", "1", "--out", str(out), "--rerun", "save")
    assert result.returncode == 0, result.stderr
    from common.dashboard_recording import read_entity_counts

    rrd = out / "inproc-none-tdpa-off-seed0" / "dashboard.rrd"
    roots = {p.split("/")[1] for p in read_entity_counts(rrd)}
    assert {"student", "teacher"} <= roots
