import csv
import json
from pathlib import Path

from gripsight.events import SlipEvent
from gripsight.sinks.events import CsvSink, JsonLinesSink

EVENTS = [
    SlipEvent.invalid(0, 0.0, "first frame"),
    SlipEvent(1, 0.033, False, 0.25, 91.5, None, True),
    SlipEvent(2, 0.066, True, 2.5, 88.0, 4, True),
]


def test_jsonl_has_the_event_keys_and_is_flushed_per_line(tmp_path: Path) -> None:
    path = tmp_path / "out" / "e.jsonl"
    sink = JsonLinesSink(path)
    sink.write(EVENTS[0])
    # Readable before close: flushed per line.
    assert json.loads(path.read_text().splitlines()[0])["reason"] == "first frame"
    for e in EVENTS[1:]:
        sink.write(e)
    sink.close()
    rows = [json.loads(line) for line in path.read_text().splitlines()]
    assert [list(r) for r in rows] == [list(SlipEvent.FIELDS)] * 3
    assert rows[2] == {"frame": 2, "stamp_s": 0.066, "slip": True, "magnitude_px": 2.5,
                       "direction_deg": 88.0, "layer": 4, "valid": True, "reason": None}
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
