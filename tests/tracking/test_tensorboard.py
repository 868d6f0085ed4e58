"""TensorBoard logging, read back from the event files."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

import pbga_torch as pb
from pbga_torch.tracking import figures
from pbga_torch.tracking.tensorboard import NullLogger, TensorBoardLogger


def events(log_dir) -> EventAccumulator:
    accumulator = EventAccumulator(
        str(log_dir), size_guidance={"scalars": 0, "histograms": 0, "images": 0, "tensors": 0}
    )
    accumulator.Reload()
    return accumulator


@pytest.fixture
def engine():
    engine = pb.PBGA(pb.Architecture(3, (4, 4), 2), pb.PBGAConfig(population=30), seed=0)
    memory = pb.ShortTermMemory(20, 3, 2)
    generator = torch.Generator().manual_seed(0)
    memory.add(torch.rand(20, 3, generator=generator), torch.rand(20, 2, generator=generator))
    return engine, memory


def test_engine_errors_speciation_and_expression_are_logged(tmp_path, engine):
    engine, memory = engine
    logger = TensorBoardLogger(tmp_path, histogram_every=2)
    logged = []
    for step in range(1, 5):
        stats = engine.step(memory)
        logged.append(stats)
        logger.log_engine("world_model", engine, stats, step)
    logger.close()
    read = events(tmp_path)
    tags = read.Tags()
    best = [e.value for e in read.Scalars("world_model/best_error/1")]
    np.testing.assert_allclose(best, [float(s.best_error[1]) for s in logged], rtol=1e-6)
    assert "world_model/mean_error/0" in tags["scalars"]
    species = [sum(read.Scalars(f"world_model/species/{p}")[-1].value for p in ("00", "01", "10", "11"))]
    assert species == [30]
    assert read.Scalars("world_model/species/10")[-1].value == logged[-1].species.get("10", 0)
    assert read.Scalars("world_model/expressed/output")[-1].value == pytest.approx(logged[-1].output_expressed)
    histograms = read.Histograms("world_model/expressed_units/hidden1")
    assert [h.step for h in histograms] == [2, 4]
    assert histograms[-1].histogram_value.num == 30
    assert set(tags["histograms"]) == {
        f"world_model/expressed_units/{layer}" for layer in ("hidden0", "hidden1", "output")
    }


def test_text_figures_and_hparams_are_logged(tmp_path):
    logger = TensorBoardLogger(tmp_path)
    logger.text("world_model/modules", "3-2-2-1 -> output 0", 5)
    figure = figures.curves([1, 2, 3], {"a": [3.0, 2.0, 1.0]}, "error", "falls")
    logger.figure("figures/errors", figure, 5)
    logger.hparams({"robot": "hermes", "seed": 2}, {"task/success_last": 0.75})
    logger.close()
    read = events(tmp_path)
    text = read.Tensors("world_model/modules/text_summary")[0]
    assert b"3-2-2-1 -> output 0" in text.tensor_proto.string_val[0]
    image = read.Images("figures/errors")[0]
    assert image.step == 5 and (image.width, image.height) == (800, 350)  # 8 x 3.5 in at 100 dpi
    assert "task/success_last" in read.Tags()["scalars"]
    plugins = read.PluginTagToContent("hparams")
    assert "_hparams_/session_start_info" in plugins
    assert len(list(tmp_path.iterdir())) == 1  # the hparams share the run's one event file


def test_the_custom_scalars_layout_gathers_each_engines_charts(tmp_path):
    from tensorboard.plugins.custom_scalar import layout_pb2

    with TensorBoardLogger(tmp_path) as logger:
        logger.layout(["world_model", "strategy"], {"task": {"success": [r"^task/success"]}})
    proto = events(tmp_path).Tensors("custom_scalars__config__")[0].tensor_proto.string_val[0]
    layout = layout_pb2.Layout.FromString(proto)
    charts = {c.title: {chart.title: list(chart.multiline.tag) for chart in c.chart} for c in layout.category}
    assert list(charts) == ["world_model", "strategy", "task"]
    assert charts["world_model"]["species (individuals per output pattern)"] == ["^world_model/species/"]
    assert charts["strategy"]["best error per output"] == ["^strategy/best_error/"]
    assert charts["task"] == {"success": ["^task/success"]}


def test_null_logger_writes_nothing(tmp_path, engine):
    engine, memory = engine
    logger = NullLogger(tmp_path / "tb")
    logger.log_engine("world_model", engine, engine.step(memory), 1)
    logger.text("t", "x", 1)
    logger.hparams({"seed": 0}, {"m": 1.0})
    logger.close()
    assert not (tmp_path / "tb").exists()


def test_histogram_every_is_checked(tmp_path):
    with pytest.raises(ValueError, match=r"logger.histogram_every must be an integer >= 1"):
        TensorBoardLogger(tmp_path, histogram_every=0)


def test_figures_are_drawn_and_saved(tmp_path):
    area = figures.species_area([1, 2], [{"01": 3, "11": 1}, {"01": 2, "10": 2}], "species")
    axes = area.axes[0]
    assert [t.get_text() for t in axes.get_legend().get_texts()] == ["01", "10", "11"]
    times = np.arange(5) * 0.5
    simulated = np.linspace(0, 1, 10).reshape(5, 2)
    panel = figures.predictions(times, simulated, simulated + 0.1, ["distance", "angle"], "fig 6")
    assert [a.get_ylabel() for a in panel.axes] == ["distance", "angle"]
    assert panel.axes[0].get_title(loc="right") == "MSE 0.0100"
    path = figures.save_png(panel, tmp_path / "predictions.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
