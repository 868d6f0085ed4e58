"""ONNX graphs of the assembled models, written operation by operation with ``onnx.helper``.

An assembled world model is a fixed composition of dense layers, sigmoids, a concatenation,
a gather and elementwise arithmetic. ``torch.onnx.export`` would trace it through
``torch.export``, which takes about 7 s in a fresh process and 2 s after that for networks
of a few dozen weights; its graph is written here directly, in milliseconds, with the same
operations in the same order as the model's ``forward`` (onnxruntime gives the model's
numbers: ``tests/core/test_world_model.py``, ``tests/core/test_scaling.py``).

Only ``save_onnx`` of the models imports this module, so importing the engine pulls in
nothing but torch.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import TensorProto, helper, numpy_helper
from torch import nn

from pbga_torch.core.scaling import MARGIN, ScaledModel
from pbga_torch.core.world_model import ChangeModel, ModuleNetwork, WorldModel

#: The ONNX operator set the graphs use (onnxruntime 1.18 and later run it).
OPSET = 17
#: The file format version, the oldest that opset 17 allows, for older runtimes.
IR_VERSION = 8
ELEMENT_TYPES = {torch.float32: TensorProto.FLOAT, torch.float64: TensorProto.DOUBLE}


class Graph:
    """The nodes and constants of one graph, each value named uniquely.

    Args:
        dtype: the models' floating dtype (float32 or float64).
    """

    def __init__(self, dtype: torch.dtype) -> None:
        if dtype not in ELEMENT_TYPES:
            raise ValueError(f"ONNX export needs float32 or float64 weights, got {dtype}")
        self.dtype = dtype
        self.element_type = ELEMENT_TYPES[dtype]
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []
        self._count = 0

    def _name(self, hint: str) -> str:
        self._count += 1
        return f"{hint}_{self._count}"

    def constant(self, value: torch.Tensor | float, hint: str = "constant") -> str:
        """A floating constant in the graph's dtype; returns its name."""
        array = torch.as_tensor(value, dtype=self.dtype).detach().cpu().numpy()
        name = self._name(hint)
        self.initializers.append(numpy_helper.from_array(array, name))
        return name

    def indices(self, values: torch.Tensor | list[int], hint: str = "indices") -> str:
        """An int64 index constant; returns its name."""
        name = self._name(hint)
        self.initializers.append(numpy_helper.from_array(np.asarray(torch.as_tensor(values).cpu(), np.int64), name))
        return name

    def node(self, op: str, inputs: list[str], **attributes: object) -> str:
        """Append one operation; returns the name of its output."""
        output = self._name(op.lower())
        self.nodes.append(helper.make_node(op, inputs, [output], **attributes))
        return output


def model_nodes(graph: Graph, model: nn.Module, x: str) -> str:
    """Append ``model``'s forward pass on the value ``x`` ``[B, n_inputs]``; returns the
    name of its output ``[B, n_outputs]``.

    Raises:
        TypeError: for a model that is not one of the assembled kinds.
    """
    if isinstance(model, ModuleNetwork):
        for linear in model.layers:  # sigmoid(x W^T + b)
            weight, bias = graph.constant(linear.weight, "weight"), graph.constant(linear.bias, "bias")
            x = graph.node("Sigmoid", [graph.node("Gemm", [x, weight, bias], transB=1)])
        return x
    if isinstance(model, WorldModel):
        outputs = [model_nodes(graph, module, x) for module in model.networks]
        joined = outputs[0] if len(outputs) == 1 else graph.node("Concat", outputs, axis=1)
        return graph.node("Gather", [joined, graph.indices(model.order, "order")], axis=1)
    if isinstance(model, ChangeModel):  # clamp(current + 2 change - 1, 0, 1)
        current = graph.node("Gather", [x, graph.indices(model.current, "current")], axis=1)
        change = graph.node("Mul", [model_nodes(graph, model.model, x), graph.constant(2.0, "two")])
        following = graph.node("Sub", [graph.node("Add", [current, change]), graph.constant(1.0, "one")])
        return graph.node("Clip", [following, graph.constant(0.0, "low"), graph.constant(1.0, "high")])
    if isinstance(model, ScaledModel):  # MemoryScaling.inputs, the model, MemoryScaling.predictions
        centred = graph.node("Sub", [x, graph.constant(model.input_mean, "input_mean")])
        scaled = graph.node("Div", [centred, graph.constant(model.input_std, "input_std")])
        outputs = model_nodes(graph, model.model, scaled)
        shifted = graph.node("Sub", [outputs, graph.constant(MARGIN, "margin")])
        spread = graph.node("Mul", [shifted, graph.constant(model.target_span, "target_span")])
        unscaled = graph.node("Div", [spread, graph.constant(1 - 2 * MARGIN, "span")])
        return graph.node("Add", [graph.constant(model.target_low, "target_low"), unscaled])
    raise TypeError(f"no ONNX graph for a {type(model).__name__}")


def save_onnx(model: nn.Module, path: Path) -> Path:
    """Write ``model`` as an ONNX model with input ``perception`` ``[batch, n_inputs]`` and
    output ``prediction`` ``[batch, n_outputs]`` (the batch size free); returns the path."""
    graph = Graph(next(model.parameters()).dtype)
    prediction = model_nodes(graph, model, "perception")
    graph.nodes.append(helper.make_node("Identity", [prediction], ["prediction"]))
    onnx_graph = helper.make_graph(
        graph.nodes,
        type(model).__name__,
        [helper.make_tensor_value_info("perception", graph.element_type, ["batch", model.n_inputs])],
        [helper.make_tensor_value_info("prediction", graph.element_type, ["batch", model.n_outputs])],
        graph.initializers,
    )
    exported = helper.make_model(onnx_graph, opset_imports=[helper.make_opsetid("", OPSET)], ir_version=IR_VERSION)
    onnx.checker.check_model(exported, full_check=True)
    onnx.save(exported, str(path))
    return path
