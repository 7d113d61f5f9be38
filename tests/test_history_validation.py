"""A damaged history file is refused with a clear error (issue 18 item 5), never a traceback or
a report drawn from nonsense; every check is planted into a real history, one at a time."""

from __future__ import annotations

import numpy as np
import pytest

import toughcal
from toughcal.cli import main
from toughcal.growth.history import load_history
from toughcal.validation import InputError


@pytest.fixture(scope="module")
def saved(tmp_path_factory):
    case = toughcal.build_case(toughcal.builtin_case_parameters("toughness"), "toughness")
    spec = toughcal.ToughnessRunSpec(mesh=toughcal.MeshSpec(kind="square", element_size=8.0))
    path = tmp_path_factory.mktemp("history") / "history.npz"
    toughcal.run_toughness(case, spec).save(path)
    with np.load(path, allow_pickle=False) as archive:
        return path, {name: archive[name] for name in archive.files}


def _damaged(tmp_path, arrays, **changes):
    path = tmp_path / "damaged.npz"
    np.savez(path, **{**arrays, **changes})
    return path


def _plants(arrays):
    n = arrays["areas"].size
    events = arrays["event_volume"].size
    return {
        "break index beyond the events": (
            {"break_event": np.where(arrays["break_event"] >= 0, events + 3, -1)},
            "break_event",
        ),
        "break index below -1": ({"break_event": np.full(n, -5)}, "break_event"),
        "areas of the wrong length": ({"areas": arrays["areas"][:-1]}, "shape"),
        "negative areas": ({"areas": -arrays["areas"]}, "areas"),
        "times out of order": ({"event_time": arrays["event_time"][::-1].copy()}, "event_time"),
        "volumes out of order": (
            {"event_volume": arrays["event_volume"][::-1].copy()},
            "event_volume",
        ),
        "an unknown status": ({"status": np.asarray("exploded")}, "status"),
    }


@pytest.mark.parametrize(
    "plant",
    [
        "break index beyond the events",
        "break index below -1",
        "areas of the wrong length",
        "negative areas",
        "times out of order",
        "volumes out of order",
        "an unknown status",
    ],
)
def test_a_damaged_history_is_refused_naming_what_is_wrong(saved, tmp_path, plant, capsys):
    _, arrays = saved
    changes, word = _plants(arrays)[plant]
    path = _damaged(tmp_path, arrays, **changes)
    with pytest.raises(InputError, match=word):
        load_history(path)
    # toughcal report refuses it with exit 2 and writes no report.
    output = tmp_path / "report"
    assert main(["report", str(path), "--output", str(output)]) == 2
    error = capsys.readouterr().err
    assert "history" in error and "Traceback" not in error
    assert not (output / "index.html").exists()


def test_the_undamaged_history_loads(saved):
    path, _ = saved
    assert load_history(path).inconsistency() is None
