"""Reading robot logs into action-perception streams."""

from __future__ import annotations

import re

import pytest
import torch

from pbga_torch.data.streams import SHIPPED_LOGS, StreamConfig, load_stream

DATA = SHIPPED_LOGS / "wall-following"
FOUR = DATA / "sensor_readings_4.data"

#: The sonar sectors of the 24-sonar log whose minima are the 4-distance log's columns.
SECTORS = {"front": list(range(10, 15)), "left": [17, 18, 19], "right": list(range(4, 9)), "back": [22, 23]}


def log(tmp_path, text: str):
    path = tmp_path / "run.data"
    path.write_text(text)
    return path


def test_the_shipped_logs_carry_their_attribution_and_licence():
    assert {p.name for p in DATA.iterdir()} == {
        "README.md",
        "LICENSE.md",
        "sensor_readings_4.data",
        "sensor_readings_24.data",
    }
    assert "CC BY 4.0" in (DATA / "README.md").read_text() and "Freire" in (DATA / "LICENSE.md").read_text()


def test_the_documented_log_loads_as_four_scaled_sensors_and_two_speeds(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a relative path falls back on the logs that ship
    stream = load_stream(StreamConfig(path="wall-following/sensor_readings_4.data"))
    assert len(stream) == 5456 and stream.sensor_names == ("front", "left", "right", "back")
    assert stream.path == FOUR.resolve()
    assert stream.perceptions.min() >= 0.0 and stream.perceptions.max() <= 1.0
    # Row 1 is "1.687,0.445,2.332,0.429,Slight-Right-Turn": metres / 5, speeds (0.2, -0.3) scaled.
    assert stream.perceptions[0].tolist() == pytest.approx([1.687 / 5, 0.445 / 5, 2.332 / 5, 0.429 / 5])
    assert stream.actions[0].tolist() == pytest.approx([0.7, 0.35])
    assert stream.labels[0] == "Slight-Right-Turn" and not stream.skipped
    assert torch.allclose(stream.to_metres(stream.perceptions[:1]), torch.tensor([[1.687, 0.445, 2.332, 0.429]]))


def test_the_minimum_over_the_24_sonars_sectors_is_the_4_distance_log():
    four = load_stream(StreamConfig(path=str(FOUR)))
    # 48 of the 24-sonar readings are a little above 5 m (up to 5.087), none is a minimum.
    sectors = load_stream(
        StreamConfig(path=str(DATA / "sensor_readings_24.data"), header=True, sensors=SECTORS, sensor_range=(0.0, 5.1))
    )
    assert torch.allclose(sectors.to_metres(sectors.perceptions), four.to_metres(four.perceptions), atol=1e-6)
    assert sectors.labels == four.labels
    assert sectors.lines[0] == 2  # line 1 is the header


def test_mean_reduction_and_pairs_with_a_stride(tmp_path):
    rows = [f"{i}.0,{i + 1}.0,Move-Forward" for i in range(7)]
    config = StreamConfig(
        path=str(log(tmp_path, "\n".join(rows) + "\n")),
        sensors={"ahead": [0, 1]},
        reduce="mean",
        sensor_range=(0.0, 10.0),
    )
    stream = load_stream(config)
    assert stream.perceptions[:, 0].tolist() == pytest.approx([(2 * i + 1) / 20 for i in range(7)])
    inputs, targets = stream.pairs(stride=3)
    assert inputs.shape == (2, 3) and targets.shape == (2, 1)
    assert targets[:, 0].tolist() == pytest.approx([7 / 20, 13 / 20])  # instants 3 and 6
    assert inputs[0].tolist() == pytest.approx([1 / 20, 0.8, 0.5])


@pytest.mark.parametrize(
    ("row", "reason"),
    [
        ("1.0,2.0,Move-Forward", r"3 fields, the configured columns need at least 5"),
        ("1.0,abc,2.0,1.0,Move-Forward", r"column 1 \(left\) is not a number: 'abc'"),
        ("1.0,nan,2.0,1.0,Move-Forward", r"column 1 \(left\) = nan is outside stream.sensor_range"),
        ("1.0,6.0,2.0,1.0,Move-Forward", r"column 1 \(left\) = 6.0 is outside stream.sensor_range \[0.0, 5.0\]"),
        ("1.0,1.0,2.0,1.0,Reverse", r"unknown command label 'Reverse'"),
    ],
)
def test_a_bad_row_is_an_error_naming_the_file_and_line(tmp_path, row, reason):
    path = log(tmp_path, "1.0,1.0,1.0,1.0,Move-Forward\n1.0,1.0,1.0,1.0,Move-Forward\n" + row + "\n")
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path.resolve()))}:3: {reason}"):
        load_stream(StreamConfig(path=str(path)))


def test_skipped_rows_are_counted_and_no_pair_spans_them(tmp_path):
    rows = [
        "1.0,1.0,1.0,1.0,Move-Forward",
        "1.5,1.0,1.0,1.0,Move-Forward",
        "x,1.0,1.0,1.0,Move-Forward",
        "2.0,1.0,1.0,1.0,Move-Forward",
        "2.5,1.0,1.0,1.0,Sharp-Right-Turn",
    ]
    stream = load_stream(StreamConfig(path=str(log(tmp_path, "\n".join(rows))), bad_rows="skip"))
    assert len(stream) == 4 and [line for line, _ in stream.skipped] == [3]
    inputs, targets = stream.pairs()
    # Pairs (line 1 -> 2) and (4 -> 5); (2 -> 4) would skip an instant.
    assert inputs[:, 0].tolist() == pytest.approx([0.2, 0.4]) and targets[:, 0].tolist() == pytest.approx([0.3, 0.5])


def test_a_missing_log_names_the_setting_and_where_it_looked(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(FileNotFoundError, match=r"stream.path 'nowhere/run.data': no such file \(looked at .*nowhere"):
        StreamConfig(path="nowhere/run.data").resolved_path()


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"reduce": "median"}, r"^StreamConfig.reduce must be one of \['min', 'mean'\]"),
        ({"bad_rows": "ignore"}, r"^StreamConfig.bad_rows must be one of \['skip', 'error'\]"),
        ({"sensors": {"front": [-1]}}, r"^StreamConfig.sensors.front\[0\] must be an integer >= 0, got -1"),
        ({"sensors": {}}, r"^StreamConfig.sensors must be a mapping of names to values"),
        ({"sensor_range": [5.0, 0.0]}, r"^StreamConfig.sensor_range must be \[low, high\] with low < high"),
        (
            {"commands": {"Move-Forward": [2.0, 0.0]}},
            r"^StreamConfig.commands.Move-Forward: linear speed 2.0 is outside linear_range \[-0.5, 0.5\]",
        ),
        ({"commands": {"Move-Forward": [0.1]}}, r"^StreamConfig.commands.Move-Forward must be a list of 2 items"),
        ({"header": "yes"}, r"^StreamConfig.header must be true or false, got 'yes'"),
    ],
)
def test_config_errors_name_the_key_and_range(settings, message):
    with pytest.raises(ValueError, match=message):
        StreamConfig(**{"path": "run.data", **settings})
