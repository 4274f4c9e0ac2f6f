import csv
import json
from pathlib import Path

import pytest

from gripsight.errors import SourceError, UsageError
from gripsight.events import SlipEvent
from gripsight.sinks.events import CsvSink, JsonLinesSink

EVENTS = [
    SlipEvent.invalid(0, 0.0, "first frame"),
    SlipEvent(
        frame=1,
        stamp_s=0.033,
        slip=False,
        magnitude_px=0.25,
        direction_deg=91.5,
        layer=None,
        valid=True,
    ),
    SlipEvent(
        frame=2, stamp_s=0.066, slip=True, magnitude_px=2.5, direction_deg=88.0, layer=4, valid=True
    ),
]


def test_jsonl_has_the_event_keys_and_is_flushed_per_line(tmp_path: Path) -> None:
    path = tmp_path / "e.jsonl"
    partial = tmp_path / "e.jsonl.partial"
    sink = JsonLinesSink(path)
    sink.write(EVENTS[0])
    # Readable before close, under the .partial name: flushed per line.
    assert json.loads(partial.read_text().splitlines()[0])["reason"] == "first frame"
    assert not path.exists()
    for e in EVENTS[1:]:
        sink.write(e)
    sink.close()
    assert not partial.exists()
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert [list(r) for r in rows] == [list(SlipEvent.FIELDS)] * 3
    assert rows[2] == {
        "frame": 2,
        "stamp_s": 0.066,
        "slip": True,
        "magnitude_px": 2.5,
        "direction_deg": 88.0,
        "layer": 4,
        "valid": True,
        "reason": None,
        "displacement_mm": None,
    }
    assert rows[0]["magnitude_px"] is None


def test_csv_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "e.csv"
    with CsvSink(path, SlipEvent.FIELDS) as sink:
        for e in EVENTS:
            sink.write(e)
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(SlipEvent.FIELDS)
    assert rows[2]["slip"] == "1" and rows[2]["layer"] == "4"
    assert rows[0]["magnitude_px"] == "" and rows[0]["valid"] == "0"
    assert float(rows[1]["direction_deg"]) == 91.5


def test_a_run_that_stops_keeps_a_partial_file_and_says_how_far(tmp_path: Path) -> None:
    path = tmp_path / "e.csv"
    path.write_text("an earlier complete run\n")
    with pytest.raises(KeyboardInterrupt) as stopped:
        with CsvSink(path, SlipEvent.FIELDS) as sink:
            sink.write(EVENTS[0])
            sink.write(EVENTS[1])
            raise KeyboardInterrupt
    # The final name is untouched; what was written is beside it, named as incomplete.
    assert path.read_text() == "an earlier complete run\n"
    partial = tmp_path / "e.csv.partial"
    with open(partial, newline="") as fh:
        assert [r["frame"] for r in csv.DictReader(fh)] == ["0", "1"]
    (note,) = stopped.value.__notes__
    assert note.startswith(f"{partial}: incomplete, 2 frames written")


def test_a_full_device_is_one_error_naming_it() -> None:
    with pytest.raises(SourceError, match="^/dev/full: cannot write: No space left"):
        with JsonLinesSink("/dev/full") as sink:
            sink.write(EVENTS[0])
    with pytest.raises(SourceError, match="^/dev/full: cannot write: No space left"):
        CsvSink("/dev/full", SlipEvent.FIELDS)


@pytest.mark.parametrize("sink", [JsonLinesSink, lambda p: CsvSink(p, SlipEvent.FIELDS)])
def test_a_folder_or_a_missing_folder_is_refused(sink: type, tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="is a folder, expected a file name"):
        sink(tmp_path)
    with pytest.raises(UsageError, match="folder .*missing does not exist"):
        sink(tmp_path / "missing" / "e.jsonl")
    assert list(tmp_path.iterdir()) == []
