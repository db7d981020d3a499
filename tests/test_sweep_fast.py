"""The sweep's fast path (a batch of runs stepped in C, flexlink.sweep.fast) against its
general path (the Python FMI loop): the same rows bit for bit, failed runs included, on
every model, in process and on Dask with a worker killed mid-sweep; the batch metrics
against a per-run computation; the envelopes' sampled runs against exact quantiles."""
from __future__ import annotations

import os
import signal
import textwrap
from pathlib import Path

import numpy as np
import pytest

from flexlink.sweep import execute, plan_of
from flexlink.sweep import rows as sweep_rows
from flexlink.sweep.metrics import trajectory_metrics
from flexlink.sweep.rows import kept_runs
from flexlink.sweep.spec import load_spec

MODELS = {  # model -> (its pulse scenario, a parameter, the uniform range drawn, outputs)
    "flexlink_slfm": ("slfm_pulse", "link_stiffness", (0.6, 1.0), ["theta", "alpha"]),
    "flexlink_tlfm_decoupled": ("tlfm_decoupled_pulse", "elbow_deflection_acc_per_deflection", (-3700.0, -3000.0),
                                ["theta1", "alpha2"]),
    "flexlink_tlfm_amm": ("tlfm_amm_pulse", "payload_mass", (0.05, 0.15), ["theta1", "alpha2"]),
}


def spec_of(folder: Path, fmu: Path, model: str, runs: int, extra: str = "", values: list | None = None):
    scenario, parameter, (low, high), outputs = MODELS[model]
    draws = (f"[parameters.{parameter}]\nvalues = {values!r}\n" if values else
             f"[sampling]\nmethod = \"lhs\"\ncount = {runs}\nseed = 5\n"
             f"[parameters.{parameter}]\ndistribution = \"uniform\"\nlow = {low}\nhigh = {high}\n")
    path = folder / f"{model}.toml"
    path.write_text(f'scenario = "{scenario}"\nreference = "scenario"\n{extra}\n[fmu]\npath = "{fmu}"\n'
                    + draws + "".join(f"[outputs.{name}]\n" for name in outputs))
    return load_spec(path)


def same_result(a, b) -> None:
    """Bit-identical tables, envelopes' trajectories and nominal run."""
    assert list(a.table.columns) == list(b.table.columns)
    for column in a.table.columns:
        x, y = a.table[column], b.table[column]
        if x.dtype == object:
            assert x.tolist() == y.tolist(), column
        else:
            np.testing.assert_array_equal(x.to_numpy(), y.to_numpy(), err_msg=column)
    np.testing.assert_array_equal(a.trajectory_runs, b.trajectory_runs)
    np.testing.assert_array_equal(a.trajectories, b.trajectories)
    np.testing.assert_array_equal(a.nominal.trajectory, b.nominal.trajectory)
    assert a.nominal.metrics.keys() == b.nominal.metrics.keys()
    np.testing.assert_array_equal(list(a.nominal.metrics.values()), list(b.nominal.metrics.values()))


def test_batch_metrics_equal_each_run_alone():
    """trajectory_metrics over a batch gives each row what it gives that row alone (bits),
    and what plain per-run numpy expressions give (the definitions, written out here)."""
    rng = np.random.default_rng(3)
    t = np.arange(3001) * 1e-3
    y = np.cumsum(rng.normal(size=(37, t.size)), axis=1)
    y[::3, 2000:] = y[::3, 2000:2001]  # some runs settle at t = 2 s
    reference = (t, np.sin(t))
    batch = trajectory_metrics(t, y, 0.02, reference)
    for i, row in enumerate(y):
        alone = trajectory_metrics(t, row[None, :], 0.02, reference)
        assert alone.keys() == batch.keys()
        np.testing.assert_array_equal([v[0] for v in alone.values()], [v[i] for v in batch.values()])
        band = 0.02 * (row.max() - row.min())
        outside = np.flatnonzero(np.abs(row - row[-1]) > band)
        settled = t[outside[-1] + 1] if len(outside) else t[0]
        expected = {"max": row.max(), "min": row.min(), "final": row[-1], "rms": np.sqrt(np.mean(row ** 2)),
                    "peak_time": t[np.argmax(np.abs(row))], "l1_error": np.abs(row - np.sin(t)).sum(),
                    # settled only if the band holds over at least the last 10 % of the run
                    "settling_time": settled if t[-1] - settled >= 0.3 else np.nan}
        for name, value in expected.items():
            assert batch[name][i] == pytest.approx(value, rel=1e-12, abs=1e-15, nan_ok=True), name
    assert batch["settling_time"][0] <= 2.0 and np.isnan(batch["settling_time"]).any()


def test_kept_runs_are_spread_evenly_and_bounded():
    assert kept_runs(7, 10) == frozenset(range(7))
    kept = sorted(kept_runs(10**6, 2000))
    assert len(kept) == 2000 and kept[0] == 0 and kept[-1] == 10**6 - 1
    gaps = np.diff(kept)
    assert gaps.min() >= 499 and gaps.max() <= 501  # (10**6 - 1) / 1999 = 500.25 apart


def test_fast_path_is_taken_for_a_native_fmu_only(tmp_path, native_fmus, python_fmus):
    spec = spec_of(tmp_path, native_fmus["flexlink_slfm"], "flexlink_slfm", 2)
    assert plan_of(spec).runner is not None and plan_of(spec, "general").runner is None
    python = spec_of(tmp_path, python_fmus["flexlink_slfm"], "flexlink_slfm", 2)
    assert plan_of(python).runner is None


def test_a_few_runs_of_each_path_are_the_same_bits(tmp_path, native_fmus):
    """The fast lane's check: the AMM with a payload that fails mid-run (50 kg) between good
    ones, on both paths and in batches of different sizes."""
    spec = spec_of(tmp_path, native_fmus["flexlink_tlfm_amm"], "flexlink_tlfm_amm", 0,
                   values=[0.1, 50.0, 0.09, 0.12])
    fast = execute(spec, in_process=True, path="fast", batch_size=5)
    general = execute(spec, in_process=True, path="general", batch_size=2)
    same_result(fast, general)
    assert fast.table["status"].tolist() == ["ok", "failed", "ok", "ok"]
    assert "fmi2DoStep returned error at t = " in fast.table["error"][1]
    assert "B(q) at the last accepted state is near-singular" in fast.table["error"][1]


def test_a_batch_of_several_chunks_gives_the_same_bits_and_survives_pickling(tmp_path, native_fmus, monkeypatch):
    """A batch larger than a chunk (batch.chunk_runs, here made two runs of the AMM's
    outputs) is run a chunk at a time: its rows are those of the general path one run per
    batch, in the order given, the failing run included; and a batch's Rows, as pickled
    between a worker and the client (its kept trajectories stacked in one array), arrive
    with the same values, run numbers, shapes and order."""
    import pickle
    from flexlink.sweep import NOMINAL, nominal_values
    from flexlink.sweep import batch as sweep_batch
    spec = spec_of(tmp_path, native_fmus["flexlink_tlfm_amm"], "flexlink_tlfm_amm", 0,
                   values=[0.1, 50.0, 0.09, 0.12, 0.11])
    plan = plan_of(spec, "fast")
    run_bytes = 8 * len(plan.output_refs) * (plan.steps + 1)
    monkeypatch.setattr(sweep_batch, "MAX_CHUNK_BYTES", 2 * run_bytes + 7)
    assert sweep_batch.chunk_runs(plan) == 2
    samples = [(NOMINAL, nominal_values(spec))] + [(run, tuple(row)) for run, row in enumerate(spec.samples.tolist())]
    chunked = sweep_batch.run_batch(plan, samples)
    assert chunked.run.tolist() == [NOMINAL, 0, 1, 2, 3, 4]
    assert chunked.status == ["ok", "ok", "failed", "ok", "ok", "ok"]
    general = plan_of(spec, "general")
    alone = [sweep_batch.run_batch(general, [sample]) for sample in samples]
    assert chunked.error == [a.error[0] for a in alone]
    np.testing.assert_array_equal(chunked.stopped_at, [a.stopped_at[0] for a in alone])
    np.testing.assert_array_equal(chunked.metrics, np.concatenate([a.metrics for a in alone]))
    assert list(chunked.trajectories) == [run for run, _ in samples]
    for a in alone:
        np.testing.assert_array_equal(chunked.trajectories[a.run[0]], a.trajectories[a.run[0]])
    sent = pickle.loads(pickle.dumps(chunked, protocol=5))
    assert sent.run.tolist() == chunked.run.tolist() and sent.status == chunked.status
    assert sent.error == chunked.error
    np.testing.assert_array_equal(sent.metrics, chunked.metrics)
    assert list(sent.trajectories) == list(chunked.trajectories)
    for run, trajectory in chunked.trajectories.items():
        assert sent.trajectories[run].shape == trajectory.shape
        np.testing.assert_array_equal(sent.trajectories[run], trajectory)
    empty = pickle.loads(pickle.dumps(sweep_rows.Rows(chunked.run[:0], [], [], chunked.stopped_at[:0],
                                                        chunked.metrics[:0])))
    assert empty.trajectories == {} and len(empty) == 0


def test_sweeps_of_one_fmu_in_one_process_each_use_their_own_plan(tmp_path, native_fmus):
    """The loaded FMU is kept per process; a later sweep of it with other parameters (two,
    then one) still runs its own plan, as the general path does."""
    fmu = native_fmus["flexlink_slfm"]
    spec_of(tmp_path, fmu, "flexlink_slfm", 0, values=[0.7, 0.9])
    path = tmp_path / "flexlink_slfm.toml"
    path.write_text(path.read_text().replace("[outputs.", "[parameters.gear_ratio]\nvalues = [60.0, 70.0]\n[outputs.", 1))
    two = load_spec(path)
    same_result(execute(two, in_process=True, path="fast"), execute(two, in_process=True, path="general"))
    one = spec_of(tmp_path, fmu, "flexlink_slfm", 0, values=[0.8])
    same_result(execute(one, in_process=True, path="fast"), execute(one, in_process=True, path="general"))


@pytest.mark.slow
@pytest.mark.parametrize("model", sorted(MODELS))
def test_hundreds_of_runs_are_the_same_bits_on_both_paths(tmp_path, native_fmus, model):
    runs = 120 if model == "flexlink_tlfm_amm" else 300
    # the first-order AMM fails for the heaviest payloads of this range: failed rows included
    spec = spec_of(tmp_path, native_fmus[model], model, runs)
    fast = execute(spec, in_process=True, path="fast")
    same_result(fast, execute(spec, in_process=True, path="general", batch_size=9))
    assert (fast.table["status"] == "ok").sum() >= runs // 2
    if model == "flexlink_tlfm_amm":
        failing = spec_of(tmp_path, native_fmus[model], model, 0, values=[0.1, 0.5, 50.0, 0.12])
        result = execute(failing, in_process=True, path="fast")
        same_result(result, execute(failing, in_process=True, path="general", batch_size=1))
        assert "failed" in result.table["status"].tolist()


@pytest.mark.slow
def test_worker_killed_mid_sweep_on_the_fast_path(tmp_path, native_fmus):
    """A LocalCluster of 2 workers, one killed after the first batch: every row once, equal
    to the general path's in this process."""
    from flexlink.sweep.cluster import Cluster, run_on_dask
    from flexlink.sweep.rows import joined, metric_columns
    from flexlink.sweep import NOMINAL, nominal_values
    spec = spec_of(tmp_path, native_fmus["flexlink_slfm"], "flexlink_slfm", 200)
    plan = plan_of(spec)
    samples = [(NOMINAL, nominal_values(spec))] + [(run, tuple(row)) for run, row in enumerate(spec.samples.tolist())]
    killed = []
    with Cluster(None, 2) as cluster:
        pids = list(cluster.client.run(os.getpid).values())

        def kill_one(count):
            if not killed:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])

        rows = joined(run_on_dask(cluster.client, plan, samples, 10, kill_one))
    assert killed and rows.run.tolist() == [NOMINAL, *range(200)]
    general = execute(spec, in_process=True, path="general").table
    np.testing.assert_array_equal(rows.metrics[1:], general[metric_columns(plan)].to_numpy(float))
    np.testing.assert_array_equal(rows.stopped_at[1:], general["stopped_at"].to_numpy(float))
    assert rows.status[1:] == general["status"].tolist() and rows.error[1:] == general["error"].tolist()


def test_envelope_of_the_kept_runs_against_exact_quantiles(tmp_path, native_fmus, monkeypatch):
    """The envelopes are percentiles over ENVELOPE_RUNS evenly spaced runs: each sampled
    percentile lies within the exact percentiles of all runs at q +- 4 sqrt(q (1 - q) / K)
    (four standard errors of a sample quantile) at every time, and equals the exact one when
    every run is kept."""
    spec = spec_of(tmp_path, native_fmus["flexlink_slfm"], "flexlink_slfm", 600)
    exact = execute(spec, in_process=True)
    assert len(exact.trajectory_runs) == 600
    monkeypatch.setattr(sweep_rows, "ENVELOPE_RUNS", 150)
    sampled = execute(spec, in_process=True)
    assert len(sampled.trajectory_runs) == 150
    np.testing.assert_array_equal(sampled.trajectories, exact.trajectories[sampled.trajectory_runs])
    for q in (5, 25, 50, 75, 95):
        p = q / 100
        margin = 100 * 4 * np.sqrt(p * (1 - p) / 150)
        estimate = np.percentile(sampled.trajectories, q, axis=0)
        low = np.percentile(exact.trajectories, max(0.0, q - margin), axis=0)
        high = np.percentile(exact.trajectories, min(100.0, q + margin), axis=0)
        assert np.all((low <= estimate) & (estimate <= high)), q


# ---- streaming to disk and --resume -------------------------------------------------------------

def test_a_stopped_sweep_keeps_its_rows_and_resume_runs_only_the_rest(tmp_path, native_fmus, monkeypatch):
    import os

    import pandas
    from flexlink.sweep import stream
    spec = spec_of(tmp_path, native_fmus["flexlink_slfm"], "flexlink_slfm", 300)
    out = tmp_path / "out"
    counts = []
    rename = os.replace

    def killed_before_the_fifth_rename(source, target):
        if Path(target).parent == out / stream.PARTS and len(list(Path(target).parent.glob("part-*.parquet"))) == 4:
            raise KeyboardInterrupt  # the fifth batch is written but never renamed
        rename(source, target)

    monkeypatch.setattr(stream.os, "replace", killed_before_the_fifth_rename)
    with pytest.raises(KeyboardInterrupt):
        execute(spec, in_process=True, batch_size=25, progress=counts.append, out=out)
    monkeypatch.undo()
    assert len(list((out / stream.PARTS).iterdir())) == 5  # four whole files and the half-done one
    kept = pandas.read_parquet(out / stream.PARTS)
    assert sorted(kept["run"]) == [-1, *range(99)]  # the nominal run and the first 99 samples
    counts.clear()
    resumed = execute(spec, in_process=True, batch_size=25, progress=counts.append, out=out, resume=True)
    assert counts[0] == 100 and sum(counts[1:]) == 201  # the rows on disk, then only the missing runs
    # the rows of the same sweep never stopped (that the fast path's rows are the general
    # path's, for these 300 SLFM runs, test_hundreds_of_runs_are_the_same_bits_on_both_paths holds)
    same_result(resumed, execute(spec, in_process=True))


@pytest.mark.slow
def test_cli_killed_mid_sweep_then_resumed_gives_every_row_once(tmp_path, native_fmus, capsys, monkeypatch):
    """The CLI and its Dask workers killed once 10 parts (200 of the 1000 runs) are on disk:
    the 40 parts still to come are a second of the worker's time, which the poll (every
    0.05 s) cannot miss. A resume of another spec into that folder is refused (the CLI's
    exit status and message, here in process: what a second interpreter would add is its
    start-up); the resume of the same spec gives every row once, equal to an uninterrupted
    run's."""
    import subprocess
    import sys
    import time
    import pandas
    from flexlink.sweep.stream import PARTS
    from harness_support import run_cli
    from flexlink.sweep_server import THREAD_VARIABLES
    runs = 1000
    spec = spec_of(tmp_path, native_fmus["flexlink_slfm"], "flexlink_slfm", runs)
    out = tmp_path / "out"
    flexlink = [str(Path(sys.executable).with_name("flexlink")), "sweep"]
    options = ["--out", str(out), "--workers", "1", "--batch-size", "20"]
    process = subprocess.Popen(flexlink + [str(spec.path)] + options, start_new_session=True,
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while len(list((out / PARTS).glob("part-*.parquet"))) < 10 and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)  # the CLI and its Dask workers
    process.wait()
    kept = pandas.read_parquet(out / PARTS)
    assert 0 < len(kept) < runs + 1 and kept["run"].is_unique and not (out / "samples.parquet").exists()
    other = spec.path.with_name("other.toml")
    other.write_text(spec.path.read_text().replace("seed = 5", "seed = 6"))
    for name in THREAD_VARIABLES:  # the CLI's sweep sets them for its workers: this process keeps its own
        monkeypatch.setenv(name, os.environ.get(name, "1"))
    code, _, err = run_cli(capsys, "sweep", other, *options, "--resume")
    assert code == 2 and "holds the rows of another sweep" in err
    subprocess.run(flexlink + [str(spec.path)] + options + ["--resume"], check=True, capture_output=True)
    table = pandas.read_parquet(out / "samples.parquet")
    assert table["run"].tolist() == list(range(runs)) and not (out / PARTS).exists()
    here = execute(spec, in_process=True).table
    for column in here.columns:
        np.testing.assert_array_equal(table[column].to_numpy(), here[column].to_numpy(), err_msg=column)


def test_the_workers_server_leaves_without_finalising_and_only_it_imports_the_exit(monkeypatch):
    """Both local servers (the sweep's and the harness's: one forkserver per process) load
    flexlink.forkserver_exit last, so its exit handler runs first; it flushes what was
    printed and ends the process, and a handler registered before it never runs."""
    import multiprocessing
    import subprocess
    import sys
    from flexlink import sweep_server
    from flexlink.harness import worker_server
    code = ("import atexit; atexit.register(print, 'finalised'); import flexlink.forkserver_exit; "
            "print('leaving', end='')")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stdout, done.stderr) == (0, "leaving", "")
    preloads = []
    context_type = type(multiprocessing.get_context("forkserver"))
    monkeypatch.setattr(context_type, "set_forkserver_preload", lambda self, names: preloads.append(names))
    for name in (*sweep_server.THREAD_VARIABLES, "MPLBACKEND"):  # the servers set them: restored after
        monkeypatch.delenv(name, raising=False)
    for plots in (True, False):
        sweep_server.prepare(plots)
        worker_server.worker_context(draw=plots)
    assert len(preloads) == 4 and all(names[-1] == "flexlink.forkserver_exit" for names in preloads)
    assert "flexlink.forkserver_exit" not in sys.modules  # this process keeps its own exit
