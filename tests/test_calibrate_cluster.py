"""`toughcal calibrate --scheduler`: the same calibration on a loopback dask cluster."""

from __future__ import annotations

import json

from toughcal.calibration.store import SweepStore
from toughcal.cli import main

TINY = ["--quick", "--final-radius-cells", "12", "--quiet"]


def _results(store_path):
    """Point results by key (the verification points carry the relation itself, so their keys
    do not depend on the output directory or the machine)."""
    with SweepStore(store_path, readonly=True) as store:
        return {row["key"]: (row["results"], row["status"]) for row in store.records()}


def test_calibrate_on_a_dask_cluster_matches_the_local_run(tmp_path, dask_scheduler_address):
    """The quick calibration (R = 12 d) in-process and through `--scheduler` on a real dask
    scheduler with two single-threaded workers (conftest): every point's results, the fitted
    relation and the verification table are identical, bit for bit (the sweep pins BLAS to one
    thread on every worker and the grids are deterministic). A second cluster run resumes:
    nothing is recomputed."""
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    for directory, extra in (
        (local, ["--workers", "0"]),
        (cluster, ["--scheduler", dask_scheduler_address]),
    ):
        directory.mkdir()
        arguments = [
            "calibrate",
            *TINY,
            "--store",
            str(directory / "store.sqlite"),
            "--output",
            str(directory),
            *extra,
        ]
        assert main(arguments) == 0
    local_results = _results(local / "store.sqlite")
    cluster_results = _results(cluster / "store.sqlite")
    assert local_results and local_results == cluster_results
    # three fit points (square, triangles, the geometric factor on squares) and eight
    # verification runs (six calibrated, two corrected)
    assert len(local_results) == 11
    assert all(status == "finished" for _, status in cluster_results.values())
    relation = json.loads((local / "relation.json").read_text())["families"]
    assert json.loads((cluster / "relation.json").read_text())["families"] == relation
    assert (local / "verification.json").read_text() == (cluster / "verification.json").read_text()
    # Resume on the cluster: every point is already finished, none runs again.
    with SweepStore(cluster / "store.sqlite", readonly=True) as store:
        before = {row["key"]: (row["finished"], row["attempts"]) for row in store.records()}
    assert (
        main(
            [
                "calibrate",
                *TINY,
                "--store",
                str(cluster / "store.sqlite"),
                "--output",
                str(cluster),
                "--scheduler",
                dask_scheduler_address,
            ]
        )
        == 0
    )
    with SweepStore(cluster / "store.sqlite", readonly=True) as store:
        after = {row["key"]: (row["finished"], row["attempts"]) for row in store.records()}
    assert after == before


def test_sweep_points_carry_the_relation_itself():
    """Verification points pass the fitted relation as JSON text (no file on a shared file
    system): it loads to the same strengths as the file, and the text has no provenance (date,
    commit), so the same fit gives the same point keys on every run."""
    from toughcal.strength.relation import inline_relation, load_relation

    shipped = load_relation()
    text = inline_relation(shipped)
    assert "provenance" not in json.loads(text)
    inline = load_relation(text)
    assert inline.families.keys() == shipped.families.keys()
    for name in shipped.families:
        assert inline.strength_factor(name, 1.0, 30.0) == shipped.strength_factor(name, 1.0, 30.0)
