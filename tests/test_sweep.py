"""flexlink sweep: sampling, metrics, failed runs, and Dask execution on real clusters (a
LocalCluster, and a `dask scheduler` with two `dask worker` processes started here), checked
row by row against the same sweep run in this process without Dask."""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas
import pytest
from scipy import stats

from flexlink.harness.scenario import load_scenario
from flexlink.sweep import execute
from flexlink.sweep.metrics import output_metrics
from flexlink.sweep.sampling import sample_table
from flexlink.sweep.spec import load_spec
from harness_support import HARNESS, run_cli

DASK = Path(sys.executable).with_name("dask")


def write_spec(folder: Path, body: str, name: str = "spec.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(body))
    return path


def amm_spec(folder: Path, fmu: Path, parameters: str, extra: str = "") -> Path:
    """The harness's AMM pulse with the given [parameters] tables, two outputs."""
    return write_spec(folder, f"""
        scenario = "tlfm_amm_pulse"
        {extra}
        [fmu]
        path = "{fmu}"
        {textwrap.dedent(parameters)}
        [outputs.theta1]
        [outputs.alpha2]
        """)


PAYLOAD_LHS = """
    [sampling]
    method = "lhs"
    count = 24
    seed = 7
    [parameters.payload_mass]
    distribution = "normal"
    mean = 0.1
    std = 0.03
    min = 0.05
    max = 0.2
    [parameters.link2_flexural_rigidity]
    distribution = "uniform"
    low = 0.8
    high = 1.2
    """


def same_rows(a: pandas.DataFrame, b: pandas.DataFrame) -> None:
    """Bit-identical tables: same columns, same strings, same floats (NaN where NaN)."""
    assert list(a.columns) == list(b.columns)
    assert len(a) == len(b)
    for column in a.columns:
        if a[column].dtype == object:
            assert a[column].tolist() == b[column].tolist(), column
        else:
            np.testing.assert_array_equal(a[column].to_numpy(), b[column].to_numpy(), err_msg=column)


# ---- metrics and sampling, against independent computations ---------------------------------

def test_metrics_of_known_signals():
    t = np.linspace(0.0, 2.0, 2001)
    tau = 0.2
    y = 1.0 - np.exp(-t / tau)
    m = output_metrics(t, y, band_fraction=0.02)
    assert m["max"] == y[-1] and m["min"] == 0.0 and m["final"] == y[-1]
    # analytic: |y - y(T)| = exp(-t/tau) - exp(-T/tau) = 0.02 (max - min) at the settling time
    band = 0.02 * (y[-1] - y[0])
    t_settle = -tau * np.log(band + np.exp(-2.0 / tau))
    assert t_settle <= m["settling_time"] <= t_settle + 1e-3
    s = np.sin(2 * np.pi * t)  # two whole periods
    m = output_metrics(t, s, 0.02, reference=(t, s - 0.5))
    assert m["rms"] == pytest.approx(np.sqrt(0.5 * 2000 / 2001), rel=1e-9)  # 2000 samples of a period pair + one 0
    assert m["peak_time"] == pytest.approx(0.25)
    assert m["l1_error"] == pytest.approx(0.5 * len(t))


def test_a_square_wave_never_settles():
    """A 1 Hz square wave's last edge is 0.5 s before the end of a 5 s run: that is not settling."""
    t = np.linspace(0.0, 5.0, 5001)
    square = np.where(np.floor(2 * t) % 2 == 0, 1.0, -1.0)
    assert np.isnan(output_metrics(t, square, 0.02)["settling_time"])
    # the same wave followed by a quiet second settles at its last edge
    t6 = np.linspace(0.0, 6.0, 6001)
    quiet = np.where(t6 < 5.0, np.where(np.floor(2 * t6) % 2 == 0, 1.0, -1.0), -1.0)
    assert output_metrics(t6, quiet, 0.02)["settling_time"] == pytest.approx(4.5)


def test_dotted_names_are_not_taken_for_metrics():
    """A foreign FMU's Modelica names hold dots: a parameter `body.mass` is no metric, and an
    output `body.phi` keeps its unit."""
    import pandas
    from flexlink.sweep.report import metric_unit
    from flexlink.sweep.output import metric_columns
    table = pandas.DataFrame(columns=["run", "status", "body.mass", "body.phi.max", "body.phi.peak_time",
                                      "theta.l1_error"])
    assert metric_columns(table) == ["body.phi.max", "body.phi.peak_time", "theta.l1_error"]
    units = {"body.phi": "rad", "theta": "rad"}
    # the L1 error is a sum over the samples: rad times samples
    assert [metric_unit(c, units) for c in metric_columns(table)] == ["rad", "s", "rad·samples"]


def test_a_kept_figure_draws_the_bytes_of_a_new_one():
    """The report draws each output's figures on the figure this thread drew the previous
    output's on: every PNG is byte for byte the one a new figure gives, across outputs of
    other scales (an axis offset), failed runs, no finished run at all, and another set of
    parameters (another shape)."""
    import io
    from matplotlib import pyplot
    from flexlink.sweep import report
    rng = np.random.default_rng(3)
    times = np.linspace(0.0, 2.0, 201)
    base = np.sin(3 * times)
    outputs = {"theta1": (1.0, 0.0), "tip_x": (1e-3, 0.85), "alpha2": (1e-8, 0.0), "theta2": (2.0, 0.5)}

    def figures(name, scale, offset, parameters):
        runs = offset + scale * (base[None, :] * rng.uniform(0.8, 1.2, (40, 1)))
        runs[::7, 150:] = np.nan  # failed runs end early
        if name == "theta2":
            runs[:] = np.nan      # no run finished
        table = pandas.DataFrame({p: rng.uniform(0.5, 1.5, 40) for p in parameters})
        for metric in ("max", "min", "final", "settling_time"):
            table[f"{name}.{metric}"] = rng.normal(offset, scale, 40)
        table["status"] = "ok"
        correlations = report_correlations(table, parameters)
        images = []
        for draw in (lambda f: report.plot_envelope(times, report.envelope_percentiles(runs), offset + scale * base,
                                                    name, "rad", f, ""),
                     lambda f: report.plot_tornado(correlations, name, f),
                     lambda f: report.plot_scatter(table, name, "m", parameters, f)):
            image = io.BytesIO()
            draw(image)
            images.append(image.getvalue())
        return images

    def forget_kept_figures():
        pyplot.close("all")
        report._kept.figures = {}

    one, two = ["link_stiffness"], ["payload_mass", "hub_inertia"]
    # (output, parameters, compared): each compared case draws on the figures of the case before
    for name, parameters, compared in (("theta1", one, False), ("tip_x", one, True), ("theta2", one, True),
                                       ("theta1", two, False), ("alpha2", two, True)):
        state = rng.bit_generator.state
        drawn = figures(name, *outputs[name], parameters)
        if compared:
            rng.bit_generator.state = state
            forget_kept_figures()
            assert figures(name, *outputs[name], parameters) == drawn, name  # and the next case's figures
    forget_kept_figures()


def test_an_envelope_is_the_quantiles_of_the_finished_runs():
    """An envelope's five percentiles at each time are those of the runs that finished (no
    NaN anywhere in the output), as Python's statistics module computes them (its inclusive
    method is numpy's linear one: R's type 7)."""
    import statistics
    from flexlink.sweep.report import ENVELOPE_QUANTILES, envelope_percentiles
    runs = np.random.default_rng(5).normal(size=(23, 9))
    runs[[2, 11], 6:] = np.nan  # two runs failed
    finished, percentiles = envelope_percentiles(runs)
    assert finished == 21 and percentiles.shape == (len(ENVELOPE_QUANTILES), 9)
    kept = np.delete(runs, [2, 11], axis=0)
    for k in range(9):
        every_5 = statistics.quantiles(kept[:, k].tolist(), n=20, method="inclusive")  # 5, 10, ..., 95 %
        expected = [every_5[q // 5 - 1] for q in ENVELOPE_QUANTILES]
        np.testing.assert_allclose(percentiles[:, k], expected, rtol=0, atol=1e-12)
    assert envelope_percentiles(np.full((3, 4), np.nan)) == (0, None)


def report_correlations(table, parameters):
    from flexlink.sweep.output import spearman
    return spearman(table, parameters)


def test_latin_hypercube_strata_and_truncated_normal(tmp_path, native_fmus):
    spec = load_spec(amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], PAYLOAD_LHS))
    values = sample_table(spec.parameters, "lhs", 24, 7)
    # uniform: each of the 24 strata of [0.8, 1.2] holds exactly one sample
    strata = np.floor((values[:, 1] - 0.8) / 0.4 * 24).astype(int)
    assert sorted(strata) == list(range(24))
    # normal truncated to [0.05, 0.2]: the same strata of scipy's own truncnorm
    truncated = stats.truncnorm((0.05 - 0.1) / 0.03, (0.2 - 0.1) / 0.03, loc=0.1, scale=0.03)
    assert sorted(np.floor(truncated.cdf(values[:, 0]) * 24).astype(int)) == list(range(24))
    many = sample_table(spec.parameters, "montecarlo", 20000, 3)
    assert many[:, 0].min() >= 0.05 and many[:, 0].max() <= 0.2
    assert np.mean(many[:, 0]) == pytest.approx(truncated.mean(), abs=4 * truncated.std() / np.sqrt(20000))


def test_grid_is_every_combination(tmp_path, native_fmus):
    spec = load_spec(write_spec(tmp_path, f"""
        scenario = "slfm_pulse"
        [fmu]
        path = "{native_fmus['flexlink_slfm']}"
        [parameters.link_stiffness]
        linspace = [0.5, 1.0, 3]
        [parameters.viscous_damping]
        values = [0.002, 0.004]
        """))
    values = sample_table(spec.parameters, spec.method, spec.count, spec.seed)
    assert values.tolist() == [[0.5, 0.002], [0.5, 0.004], [0.75, 0.002], [0.75, 0.004],
                               [1.0, 0.002], [1.0, 0.004]]


def test_uniform_draws_are_scipys_and_grid_rows_repeat_the_draws(tmp_path, native_fmus):
    """The uniform distribution without scipy.stats gives scipy's uniform ppf bit for bit;
    a grid combined with draws gives every combination with the same draws, in order."""
    spec = load_spec(write_spec(tmp_path, f"""
        scenario = "slfm_pulse"
        [fmu]
        path = "{native_fmus['flexlink_slfm']}"
        [sampling]
        method = "montecarlo"
        count = 5000
        seed = 11
        [parameters.viscous_damping]
        values = [0.002, 0.004]
        [parameters.link_stiffness]
        distribution = "uniform"
        low = 0.6
        high = 1.0
        """))
    u = np.random.default_rng(11).random((5000, 1))[:, 0]
    np.testing.assert_array_equal(spec.parameters[1].from_unit(u), stats.uniform(loc=0.6, scale=1.0 - 0.6).ppf(u))
    values = sample_table(spec.parameters, spec.method, spec.count, spec.seed)
    np.testing.assert_array_equal(values[:, 0], [0.002] * 5000 + [0.004] * 5000)
    np.testing.assert_array_equal(values[:5000, 1], values[5000:, 1])


def test_rank_correlations_are_scipys():
    from flexlink.sweep.output import spearman
    rng = np.random.default_rng(2)
    x = rng.random(500)
    y = np.round(10 * x + rng.normal(size=500), 1)  # ties
    y[::9] = np.nan  # a settling time that never came: left out
    table = pandas.DataFrame({"status": ["ok"] * 499 + ["failed"], "k": x, "theta.max": y,
                              "theta.min": np.ones(500)})
    ours = spearman(table, ["k"])
    finite = np.isfinite(y[:499])
    assert ours.loc["theta.max", "k"] == pytest.approx(stats.spearmanr(x[:499][finite], y[:499][finite]).statistic,
                                                       rel=1e-12)
    assert np.isnan(ours.loc["theta.min", "k"])  # a constant column


# ---- runs in this process -----------------------------------------------------------------------

def test_nominal_run_matches_the_reference_and_a_stiffer_link_differs(tmp_path, native_fmus):
    """The sweep's own master loop against the harness's independent reference solver."""
    path = write_spec(tmp_path, f"""
        scenario = "slfm_pulse"
        reference = "scenario"
        trajectory_points = 3001
        [fmu]
        path = "{native_fmus['flexlink_slfm']}"
        [parameters.link_stiffness]
        values = [0.7883, 1.2]
        [outputs.theta]
        [outputs.alpha]
        """)
    result = execute(load_spec(path), in_process=True)
    scenario = load_scenario(HARNESS / "slfm_pulse" / "scenario.toml")
    from flexlink.harness.refdata import load_reference
    reference = load_reference(scenario, "flexlink_slfm").data
    for j, name in enumerate(("theta", "alpha")):
        np.testing.assert_allclose(result.nominal.trajectory[:, j], reference[name], rtol=0, atol=1e-8)
    table = result.table
    assert table["theta.l1_error"][0] < 3001 * 1e-8            # K_s at its nominal value
    assert table["alpha.l1_error"][1] > 1e3 * table["alpha.l1_error"][0]
    assert table["theta.max"][0] == pytest.approx(np.max(reference["theta"]), abs=1e-8)


def test_batches_and_instance_reuse_give_identical_rows(tmp_path, native_fmus):
    spec = load_spec(amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], PAYLOAD_LHS.replace("24", "6")))
    one = execute(spec, in_process=True, batch_size=1).table      # a fresh instance per run
    reused = execute(spec, in_process=True, batch_size=7).table   # one instance, fmi2Reset between runs
    same_rows(one, reused)
    ok = one[one["status"] == "ok"]
    assert len(ok) >= 3 and ok["theta1.max"].nunique() == len(ok)


def test_failing_sample_is_a_row(tmp_path, native_fmus):
    """A payload of 50 kg makes the AMM's step fail; the runs around it are untouched."""
    path = amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], """
        [parameters.payload_mass]
        values = [0.1, 50.0, 0.09]
        """)
    spec = load_spec(path)
    table = execute(spec, in_process=True, batch_size=3).table
    assert table["status"].tolist() == ["ok", "failed", "ok"]
    assert "fmi2DoStep returned error at t = " in table["error"][1]
    assert "step at t = " in table["error"][1].split(" s: ", 1)[1]  # the FMU's own message follows
    assert np.isnan(table["theta1.max"][1]) and table["stopped_at"][1] < 5.0
    alone = execute(load_spec(amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], """
        [parameters.payload_mass]
        values = [0.09]
        """)), in_process=True).table
    assert table["theta1.max"][2] == alone["theta1.max"][0]


# ---- Dask -----------------------------------------------------------------------------------

def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_csv_table_reads_back_to_the_same_rows(tmp_path):
    """Every float to the last bit, NaN as NaN, an error text with a comma and quotes whole."""
    from flexlink.sweep.output import write_table_csv
    table = pandas.DataFrame({"run": [0, 1, 2], "payload_mass": [0.1, 1 / 3, np.nextafter(0.12, 1)],
                              "status": ["ok", "failed", "ok"], "error": ["", 'fmi2DoStep: "x", 1', ""],
                              "theta1.max": [np.pi, np.nan, -2.5e-300]})
    write_table_csv(table, tmp_path / "samples.csv")
    back = pandas.read_csv(tmp_path / "samples.csv", keep_default_na=False, na_values={"theta1.max": [""]})
    pandas.testing.assert_frame_equal(back, table)


@pytest.fixture(scope="module")
def dask_cluster():
    """A `dask scheduler` and two `dask worker` processes (each with its nanny) on 127.0.0.1."""
    from distributed import Client
    address = f"tcp://127.0.0.1:{free_port()}"
    common = ["--no-dashboard"]
    # one retry of a task whose worker died, then Dask gives up on it (KilledWorker): keeps
    # the crashing-FMU test short
    env = os.environ | {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
    processes = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port",
                                   address.rsplit(":", 1)[1], *common], env=env,
                                  stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)]
    try:
        for _ in range(2):
            processes.append(subprocess.Popen([str(DASK), "worker", address, "--nthreads", "1", "--host",
                                               "127.0.0.1", *common],
                                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                              start_new_session=True))
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=60)
        yield address
    finally:
        # each process leads its own session: its group holds the nanny's worker process too
        for process in processes:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait()


@pytest.mark.slow
def test_cli_on_an_external_scheduler(tmp_path, capsys, native_fmus, dask_cluster):
    path = amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], PAYLOAD_LHS.replace("24", "10"))
    code, out, err = run_cli(capsys, "sweep", path, "--out", tmp_path / "out", "--scheduler",
                             dask_cluster, "--batch-size", "3")
    assert code == 0, err
    here = execute(load_spec(path), in_process=True).table
    ok = int((here["status"] == "ok").sum())
    # the nominal run is not a sample row
    assert f"10 runs ({ok} ok, {10 - ok} failed)" in out and "on 2 Dask worker(s)" in out
    on_dask = pandas.read_parquet(tmp_path / "out" / "samples.parquet")
    same_rows(on_dask, here)
    csv = pandas.read_csv(tmp_path / "out" / "samples.csv")
    np.testing.assert_array_equal(csv["theta1.max"].to_numpy(float), on_dask["theta1.max"].to_numpy())
    page = (tmp_path / "out" / "index.html").read_text()
    for image in ("envelope_theta1.png", "tornado_alpha2.png", "scatter_theta1.png"):
        assert f'src="{image}"' in page and (tmp_path / "out" / image).stat().st_size > 5000


@pytest.mark.slow
def test_worker_killed_mid_sweep_loses_and_duplicates_no_row(tmp_path, native_fmus, dask_cluster):
    from distributed import Client
    path = amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], PAYLOAD_LHS.replace("24", "40"))
    spec = load_spec(path)
    with Client(dask_cluster) as client:
        pids = list(client.run(os.getpid).values())
    killed = []

    def kill_after_first_batch(count):
        if not killed:
            os.kill(pids[0], signal.SIGKILL)
            killed.append(pids[0])

    result = execute(spec, scheduler=dask_cluster, batch_size=2, progress=kill_after_first_batch)
    assert killed
    with pytest.raises(ProcessLookupError):
        os.kill(killed[0], 0)
    assert result.table["run"].tolist() == list(range(40))
    here = execute(spec, in_process=True)
    same_rows(result.table, here.table)
    np.testing.assert_array_equal(result.nominal.trajectory, here.nominal.trajectory)


def crashing_fmu(folder: Path) -> Path:
    """A pythonfmu FMU whose do_step kills its own process when its parameter `crash` is set."""
    from pythonfmu import FmuBuilder
    script = folder / "sweep_crasher.py"
    script.write_text(textwrap.dedent("""
        import os
        import signal
        from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


        class sweep_crasher(Fmi2Slave):
            def __init__(self, **kwargs):
                super().__init__(**kwargs)
                self.u, self.y, self.crash = 0.0, 0.0, 0.0
                self.register_variable(Real("u", causality=Fmi2Causality.input))
                self.register_variable(Real("y", causality=Fmi2Causality.output))
                self.register_variable(Real("crash", causality=Fmi2Causality.parameter,
                                            variability=Fmi2Variability.tunable))

            def do_step(self, current_time, step_size):
                if self.crash > 0.5:
                    os.kill(os.getpid(), signal.SIGKILL)
                self.y = self.u + current_time + step_size
                return True
        """))
    return Path(FmuBuilder.build_FMU(script, dest=folder / "sweep_crasher.fmu"))


@pytest.mark.slow
def test_run_that_crashes_its_worker_is_a_failed_row(tmp_path, dask_cluster):
    path = write_spec(tmp_path, f"""
        start = 0.0
        stop = 0.01
        step = 0.001
        [inputs.u]
        shape = "constant"
        value = 1.0
        [fmu]
        path = "{crashing_fmu(tmp_path)}"
        [parameters.crash]
        values = [0.0, 1.0, 0.0, 0.0]
        """)
    table = execute(load_spec(path), scheduler=dask_cluster, batch_size=2).table
    assert table["status"].tolist() == ["ok", "failed", "ok", "ok"]
    assert "the worker process died running this sample (2 times, alone on its worker)" in table["error"][1]
    assert table["y.final"][0] == pytest.approx(1.01)  # u + t + h at the last step, t = 0.009


@pytest.mark.slow
def test_local_cluster_with_one_worker_gives_the_same_rows(tmp_path, native_fmus):
    path = amm_spec(tmp_path, native_fmus["flexlink_tlfm_amm"], PAYLOAD_LHS.replace("24", "8"))
    spec = load_spec(path)
    on_one = execute(spec, workers=1, batch_size=3)
    assert on_one.workers == 1
    same_rows(on_one.table, execute(spec, in_process=True, batch_size=8).table)


# ---- bad specs ------------------------------------------------------------------------------

BAD_SPECS = [
    ("colour = 1\n", "spec.toml:{line}: colour: unknown key"),
    ("[parameters.payload_mass]\nvalues = [-0.1, 0.2]\n",
     "[parameters.payload_mass]: -0.1 lies outside the valid range of payload_mass [0, inf] kg"),
    ("[parameters.payload_mass]\ndistribution = \"normal\"\nmean = 0.1\nstd = 0.02\nmin = -1.0\n",
     "-1.0 lies outside the valid range of payload_mass"),
    ("[parameters.payload_mass]\ndistribution = \"normal\"\nmean = 0.1\nstd = 0.0\n",
     "[parameters.payload_mass] std: 0.0 must be positive"),
    ("[parameters.hub_mass]\nvalues = [1.0]\n", "'hub_mass' is not a parameter of flexlink_tlfm_amm_native"),
    ("[parameters.payload_mass]\ndistribution = \"uniform\"\nlow = 0.1\nhigh = 0.2\n",
     "missing key 'count' (needed by payload_mass"),
    ("[parameters.payload_mass]\nlinspace = [0.1, 0.2]\n", "[0.1, 0.2] must be [first, last, count]"),
    # inside the modelDescription's closed [0, inf), refused by the model's own open bound
    ("[parameters.link1_flexural_rigidity]\nvalues = [1.0, 0.0]\n",
     "[parameters.link1_flexural_rigidity]: 0.0 is not a valid link1_flexural_rigidity: must be positive"),
    ("[parameters.modes_link1]\nvalues = [1, 2.5]\n", "2.5 is not a whole number, and modes_link1 is an Integer"),
    ("[parameters.modes_link1]\ndistribution = \"uniform\"\nlow = 1\nhigh = 3\n",
     "'modes_link1' is an Integer parameter: give a grid"),
    ("[parameters.payload_mass]\nvalues = [0.1]\n[outputs.theta]\n", "'theta' is not an output"),
    ("stop = 2.0\n[parameters.payload_mass]\nvalues = [0.1]\n", "give either a scenario or inline"),
]


@pytest.mark.parametrize("body, message", BAD_SPECS)
def test_bad_spec_exits_2_naming_file_and_key(tmp_path, capsys, native_fmus, body, message):
    fmu = native_fmus["flexlink_tlfm_amm"]
    spec = tmp_path / "spec.toml"
    spec.write_text(f'scenario = "tlfm_amm_pulse"\n{body}[fmu]\npath = "{fmu}"\n')
    line = 1 + next((i for i, text in enumerate(spec.read_text().splitlines()) if text.startswith("colour")), 0)
    code, out, err = run_cli(capsys, "sweep", spec, "--out", tmp_path / "out")
    assert code == 2
    assert message.format(line=line) in err and str(spec) in err
    assert not (tmp_path / "out").exists()


def test_bad_options_and_fmu(tmp_path, capsys):
    spec = write_spec(tmp_path, """
        scenario = "slfm_pulse"
        [fmu]
        model = "flexlink_slfm"
        variant = "java"
        [parameters.link_stiffness]
        values = [1.0]
        """)
    code, _, err = run_cli(capsys, "sweep", spec, "--out", tmp_path / "out")
    assert code == 2 and "spec.toml:5: [fmu] variant: 'java' must be one of native, python" in err
    code, _, err = run_cli(capsys, "sweep", spec, "--out", tmp_path / "out", "--workers", "0")
    assert code == 2 and "--workers: 0 must be at least 1" in err
    spec.write_text(spec.read_text().replace('"java"', '"native"'))
    code, _, err = run_cli(capsys, "sweep", spec, "--out", tmp_path / "out", "--scheduler", "tcp://127.0.0.1:1")
    assert code == 2 and "--scheduler: cannot reach a Dask scheduler at 'tcp://127.0.0.1:1'" in err
    assert not (tmp_path / "out").exists()
