"""A legitimate synthetic fitness for testing the GA and the run machinery without physics.

``weighted_bits``: fitness = genome · w with fixed integer weights (seeded), computed in
integers so it is exact (a float dot product may round differently with the batch size).
``ones_count``: the number of 1 bits (many ties, for the tie-breaking rules).

Run as a script it is a stand-in user of the library, for the kill -9 tests:
    python evolve_synthetic.py RUN_DIR GENERATIONS SEED [known]    (creates the run, or resumes it;
    ``known``: the fitness declared deterministic, so known scores are reused)
"""

from __future__ import annotations

import sys
import time

import numpy as np

GENOME_BITS = 192
WEIGHTS = np.random.default_rng(20240601).integers(-9, 10, size=GENOME_BITS)


def weighted_bits(genomes: np.ndarray) -> np.ndarray:
    """(n, L) uint8 -> (n,) float, exact."""
    return (np.asarray(genomes, dtype=np.int64) @ WEIGHTS[: genomes.shape[1]]).astype(float)


def ones_count(genomes: np.ndarray) -> np.ndarray:
    return np.asarray(genomes, dtype=np.int64).sum(axis=1).astype(float)


def with_extras(genomes: np.ndarray):
    from gaitbot.evolve import Evaluation

    f = weighted_bits(genomes)
    return Evaluation(f, {"ones": np.asarray(genomes, dtype=np.int64).sum(axis=1), "even": f % 2 == 0})


def snapshot(run_dir) -> dict:
    """The deterministic part of a run folder (the determinism contract): lineage.jsonl's
    bytes, history.csv without its wall-time columns, checkpoint.json without elapsed_s."""
    import json
    from pathlib import Path

    from gaitbot.evolve import deterministic_history

    run_dir = Path(run_dir)
    ck = json.loads((run_dir / "checkpoint.json").read_text())
    ck.pop("elapsed_s")
    return {"lineage": (run_dir / "lineage.jsonl").read_bytes(),
            "history": deterministic_history(run_dir), "checkpoint": ck}


def same_results(a, b) -> bool:
    """Runs ``a`` and ``b`` gave the same results, whether or not each reused known scores: their
    snapshots but checkpoint.json's known scores and history.csv's byte length (wall times)."""
    sa, sb = snapshot(a), snapshot(b)
    for s in (sa, sb):
        s["checkpoint"].pop("known")
        s["checkpoint"].pop("history_bytes")
    return sa == sb


def main(argv: list[str]) -> int:
    from gaitbot.evolve import GAConfig, create_run, run_generations

    run_dir, generations, seed = argv[0], int(argv[1]), int(argv[2])
    from pathlib import Path

    if not (Path(run_dir) / "config.json").exists():
        create_run(run_dir, genome_bits=GENOME_BITS, seed=seed, config=GAConfig(generations=generations),
                   evaluation={"kind": "synthetic-weighted-bits"})

    def slow(genomes):  # a little wall time per generation, so a kill lands at varied points
        time.sleep(0.002)
        return with_extras(genomes)

    from gaitbot.evolve.known import Deterministic

    run_generations(run_dir, Deterministic(slow) if argv[3:] == ["known"] else slow, plot_every=0)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
