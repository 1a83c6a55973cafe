"""Worker processes for :mod:`train.es`: each scores a share of a generation's members.

A generation's members are independent given θ, so they split across processes. Every worker
builds the same training families from the run's :class:`~train.es.ESConfig` and draws the
same episodes from the same seed (``BatchSim.reset(repeat=E)`` depends on the seed and E only),
so a member scored in a worker meets exactly the episodes its antithetic partner meets here:
the pairing holds across processes. Workers start with the ``spawn`` method (no forked OpenMP
or numba state) and load the compiled kernels from the cache the parent has just used.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
from typing import Any

import numpy as np

UNPAIRED_SEED_STRIDE = 7919
"""With ``paired=False`` worker k draws from seed + (k + 1)·stride: its own episodes."""


def _serve(connection: Any, fields: dict[str, Any], members: int) -> None:
    from train.es import ESConfig, Families, MLPPopulation, training_families
    from train.kernel_threads import set_kernel_threads

    set_kernel_threads(1)  # one of the parallel parts

    config = ESConfig(**fields)
    scenarios, env_config = training_families(config)
    run = Families(scenarios, env_config, members, config.episodes)
    population = MLPPopulation(run.observation_size, config.hidden)
    connection.send("ready")
    while True:
        message = connection.recv()
        if message is None:
            connection.close()
            return
        thetas, normalization, anchor, seed, paired = message
        population.anchor = anchor
        result = run.returns(population, thetas, normalization, seed, paired=paired)
        connection.send(result["reward"])


class WorkerPool:
    """``config.workers − 1`` processes of ``members`` members each."""

    def __init__(self, config: Any, members: int) -> None:
        context = multiprocessing.get_context("spawn")
        fields = dataclasses.asdict(config)
        fields["workers"], fields["progress_bar"] = 1, False
        self.members = members
        self.connections, self.processes = [], []
        for _ in range(config.workers - 1):
            mine, theirs = context.Pipe()
            process = context.Process(target=_serve, args=(theirs, fields, members), daemon=True)
            process.start()
            theirs.close()  # the worker's end lives in the worker: its exit is our EOF
            self.connections.append(mine)
            self.processes.append(process)
        try:
            for connection in self.connections:
                if self._receive(connection) != "ready":
                    raise RuntimeError("an ES worker did not start")
        except BaseException:
            self.close()
            raise

    def _receive(self, connection: Any) -> Any:
        try:
            return connection.recv()
        except (EOFError, OSError):
            codes = [p.exitcode for p in self.processes]
            raise RuntimeError(
                f"an ES worker process exited (exit codes {codes}). Workers start with "
                "multiprocessing's spawn method, which re-imports the main script: a script "
                "that calls train.es.train with workers > 1 must guard its entry point with "
                '`if __name__ == "__main__":`'
            ) from None

    def submit(self, thetas: np.ndarray, normalization: Any, anchor: Any, seed: int,
               paired: bool) -> None:  # fmt: skip
        """Send each worker its block of ``thetas`` (workers × members rows, in order)."""
        for k, connection in enumerate(self.connections):
            block = thetas[k * self.members : (k + 1) * self.members]
            own_seed = seed if paired else seed + (k + 1) * UNPAIRED_SEED_STRIDE
            connection.send((block, normalization, anchor, own_seed, paired))

    def collect(self) -> np.ndarray:
        """The workers' rewards, in the order their blocks were sent."""
        return np.concatenate([self._receive(connection) for connection in self.connections])

    def close(self) -> None:
        for connection in self.connections:
            try:
                connection.send(None)
            except (BrokenPipeError, OSError):
                pass
        for process in self.processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
