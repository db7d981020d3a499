"""A LocalCluster's close is quiet: what its workers and nannies log while they shut down
(under load, a heartbeat that races the scheduler's close logs a traceback) does not reach
the user's terminal, and the logging levels of the user's process are as they were."""
from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

# Plugins that log at ERROR while the worker (in its own process) and the nanny (in this
# one) close: the two places the race logs from
SCRIPT = textwrap.dedent("""
    import logging
    from distributed.diagnostics.plugin import NannyPlugin, WorkerPlugin
    from flexlink.sweep.cluster import Cluster

    class NoisyWorker(WorkerPlugin):
        def teardown(self, worker):
            logging.getLogger("distributed.worker").error("worker noise at close")

    class NoisyNanny(NannyPlugin):
        def teardown(self, nanny):
            logging.getLogger("distributed.nanny").error("nanny noise at close")

    if __name__ == "__main__":
        levels = {name: logging.getLogger(name).level for name in ("distributed", "tornado", "asyncio")}
        cluster = Cluster(workers=1)
        cluster.client.register_plugin(NoisyWorker())
        cluster.client.register_plugin(NoisyNanny())
        assert cluster.client.submit(sum, [1, 2]).result() == 3
        cluster.close()
        after = {name: logging.getLogger(name).level for name in levels}
        assert after == levels, (levels, after)
        logging.getLogger("distributed").error("after close, logging works again")
""")


@pytest.mark.slow  # a Dask cluster
def test_closing_the_local_cluster_is_quiet(tmp_path):
    script = tmp_path / "close.py"
    script.write_text(SCRIPT)
    run = subprocess.run([sys.executable, script.name], cwd=tmp_path, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "noise at close" not in run.stderr, run.stderr
    assert "after close, logging works again" in run.stderr
