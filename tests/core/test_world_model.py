import onnxruntime
import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.express import Phenotype
from pbga_torch.core.genome import Population
from pbga_torch.core.world_model import ChangeModel, change_targets
from tests.populations import random_population

ARCH = pb.Architecture(n_inputs=5, hidden=(6, 4), n_outputs=3)


def assembled(seed: int) -> tuple[Population, torch.Tensor, pb.WorldModel]:
    population = random_population(ARCH, 40, seed=seed)
    errors = torch.rand(40, 3, generator=torch.Generator().manual_seed(seed))
    errors = errors.masked_fill(~population.output_patterns(), float("inf"))
    return population, errors, pb.WorldModel.assemble(population, errors)


def test_each_output_comes_from_its_best_expresser():
    _population, errors, model = assembled(seed=0)
    best = errors.argmin(0).tolist()
    covered = {k: m.individual for m in model.networks for k in m.outputs}
    assert covered == dict(enumerate(best))
    assert model.individuals == list(dict.fromkeys(best))  # distinct, in output order


def test_predictions_equal_the_population_batched_predictions():
    population, errors, model = assembled(seed=1)
    inputs = torch.rand(32, 5, generator=torch.Generator().manual_seed(2))
    batched = Phenotype(population)(inputs)
    expected = torch.stack([batched[i, :, k] for k, i in enumerate(errors.argmin(0).tolist())], 1)
    torch.testing.assert_close(model(inputs), expected, rtol=1e-5, atol=1e-6)


def test_a_module_with_an_empty_hidden_layer_predicts_from_biases_alone():
    population = random_population(ARCH, 4, seed=3)
    population.promoters[:, ARCH.layout.unit_slices[1]] = False  # second hidden layer off
    population.promoters[:, ARCH.layout.unit_slices[2]] = True
    errors = torch.tensor([[0.1, 0.1, 0.1], [1, 1, 1], [1, 1, 1], [1, 1, 1]])
    model = pb.WorldModel.assemble(population, errors)
    inputs = torch.rand(7, 5, generator=torch.Generator().manual_seed(4))
    torch.testing.assert_close(model(inputs), Phenotype(population)(inputs)[0], rtol=1e-5, atol=1e-6)
    n_first = int(population.promoters[0, ARCH.layout.unit_slices[0]].sum())
    assert model.describe() == [f"5-{n_first}-0-3 -> outputs 0, 1, 2"]


@pytest.mark.parametrize(("empty", "shape"), [((0,), "5-0-4-4-3"), ((1, 2), "5-6-0-0-3"), ((0, 1, 2), "5-0-0-0-3")])
def test_modules_with_empty_layers_equal_the_batched_phenotype(empty, shape):
    """An empty first hidden layer, two consecutive empty layers, or all of them: what the
    compact module computes is what the masked population computes."""
    arch = pb.Architecture(n_inputs=5, hidden=(6, 4, 4), n_outputs=3)
    population = random_population(arch, 3, seed=5)
    population.promoters[:] = True
    for layer in empty:
        population.promoters[:, arch.layout.unit_slices[layer]] = False
    errors = torch.tensor([[0.1, 0.1, 0.1], [1, 1, 1], [1, 1, 1]])
    model = pb.WorldModel.assemble(population, errors)
    inputs = torch.rand(9, 5, generator=torch.Generator().manual_seed(6))
    torch.testing.assert_close(model(inputs), Phenotype(population)(inputs)[0], rtol=1e-5, atol=1e-6)
    assert model.describe() == [f"{shape} -> outputs 0, 1, 2"]


def test_modules_are_nn_linear_layers_of_their_own_in_the_genes_dtype():
    """The layers are plain ``nn.Linear`` parameters: in the population's dtype, sharing no
    memory with its genes (a population bred on afterwards leaves the model as it was)."""
    population, errors, _ = assembled(seed=7)
    population = population.with_genes(population.genes.double())
    model = pb.WorldModel.assemble(population, errors)
    inputs = torch.rand(8, 5, generator=torch.Generator().manual_seed(8), dtype=torch.float64)
    before = model(inputs)
    population.genes.add_(1.0)
    assert torch.equal(model(inputs), before)
    for layer in (linear for m in model.networks for linear in m.layers):
        assert isinstance(layer, torch.nn.Linear)
        assert layer.weight.dtype == torch.float64 and layer.weight.requires_grad
        assert tuple(layer.weight.shape) == (layer.out_features, layer.in_features)
        assert tuple(layer.bias.shape) == (layer.out_features,)
    assert set(model.state_dict()) == {
        f"networks.{i}.layers.{j}.{name}"
        for i, m in enumerate(model.networks)
        for j in range(len(m.layers))
        for name in ("weight", "bias")
    }


def test_the_batched_function_equals_the_modules_one_after_the_other():
    """Over models with modules of different widths (padded to the widest) and modules of
    several outputs, and the change model around them: the same numbers up to rounding."""
    shapes = set()
    shared = random_population(ARCH, 3, seed=9)
    shared.promoters[:, ARCH.layout.unit_slices[-1]] = True
    two_and_one = pb.WorldModel.assemble(shared, torch.tensor([[0.1, 0.1, 1], [1, 1, 0.1], [1, 1, 1]]))
    for seed, model in [(seed, assembled(seed)[2]) for seed in range(6)] + [(6, two_and_one)]:
        shapes |= {(tuple(m.expressed[:-1]), len(m.outputs)) for m in model.networks}
        inputs = torch.rand(50, 5, generator=torch.Generator().manual_seed(seed))
        with torch.no_grad():
            torch.testing.assert_close(model.batched()(inputs), model(inputs), rtol=1e-6, atol=1e-6)
            for current in ([0, 1, 2], [4, 0, 2]):  # a slice of the inputs, or picked ones
                change = ChangeModel(model, current)
                torch.testing.assert_close(change.batched()(inputs), change(inputs), rtol=1e-6, atol=1e-6)
    assert len({hidden for hidden, _ in shapes}) > 1 and max(outputs for _, outputs in shapes) > 1


def test_describe_uses_the_paper_notation():
    population, _errors, model = assembled(seed=5)
    for line, module in zip(model.describe(), model.networks):
        units = ARCH.layout
        i = module.individual
        sizes = [int(population.promoters[i, units.unit_slices[l]].sum()) for l in range(2)]
        label = "output" if len(module.outputs) == 1 else "outputs"
        assert line == f"5-{sizes[0]}-{sizes[1]}-{len(module.outputs)} -> {label} " + ", ".join(
            map(str, module.outputs)
        )


def test_an_output_nobody_expresses_is_a_clear_error():
    population = random_population(ARCH, 6, seed=6)
    population.promoters[:, ARCH.layout.unit_slices[2].start + 1] = False
    errors = torch.zeros(6, 3).masked_fill(~population.output_patterns(), float("inf"))
    with pytest.raises(ValueError, match=r"no individual expresses output\(s\) \[1\]"):
        pb.WorldModel.assemble(population, errors)


def test_torch_export_gives_the_same_numbers():
    _, _, model = assembled(seed=7)
    inputs = torch.rand(11, 5, generator=torch.Generator().manual_seed(8))
    batch = torch.export.Dim("batch")
    exported = torch.export.export(model, (inputs,), dynamic_shapes={"x": {0: batch}})
    other = torch.rand(3, 5, generator=torch.Generator().manual_seed(9))
    torch.testing.assert_close(exported.module()(inputs), model(inputs))
    torch.testing.assert_close(exported.module()(other), model(other))


def test_onnx_export_runs_in_onnxruntime_with_the_same_numbers(tmp_path):
    _, _, model = assembled(seed=10)
    path = model.save_onnx(tmp_path / "world_model.onnx")
    session = onnxruntime.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    for batch in (1, 13):
        inputs = torch.rand(batch, 5, generator=torch.Generator().manual_seed(batch))
        (onnx_out,) = session.run(None, {"perception": inputs.numpy()})
        torch.testing.assert_close(torch.from_numpy(onnx_out), model(inputs).detach(), rtol=1e-5, atol=1e-6)


def test_a_change_model_adds_the_predicted_change_to_the_current_value(tmp_path):
    _, _, model = assembled(0)
    inputs = torch.rand(64, model.n_inputs, generator=torch.Generator().manual_seed(1))
    current = list(range(model.n_outputs))
    change = ChangeModel(model, current)
    with torch.no_grad():
        expected = (inputs[:, current] + 2 * model(inputs) - 1).clamp(0, 1)
        torch.testing.assert_close(change(inputs), expected)
    assert change.describe() == model.describe()
    session = onnxruntime.InferenceSession(str(change.save_onnx(tmp_path / "change.onnx")))
    (exported,) = session.run(None, {"perception": inputs.numpy()})
    torch.testing.assert_close(torch.from_numpy(exported), expected, rtol=1e-5, atol=1e-6)
    with pytest.raises(ValueError, match=r"one current-value input per output"):
        ChangeModel(model, current[:-1])


def test_change_targets_invert_what_the_change_model_adds():
    rng = torch.Generator().manual_seed(0)
    current, following = torch.rand(100, 3, generator=rng), torch.rand(100, 3, generator=rng)
    targets = change_targets(current, following)
    assert targets.min() >= 0 and targets.max() <= 1
    torch.testing.assert_close(current + 2 * targets - 1, following)


@pytest.mark.parametrize("fill", [float("inf"), float("nan")])
def test_an_output_whose_expressers_all_err_infinitely_goes_to_its_first_expresser(fill):
    population = random_population(ARCH, 6, seed=4)
    outputs = ARCH.layout.unit_slices[-1]
    population.promoters[:, outputs] = True
    population.promoters[:3, outputs.start] = False  # rows 0-2 do not express output 0
    errors = torch.rand(6, 3, generator=torch.Generator().manual_seed(4))
    errors[:, 0] = fill
    errors = errors.masked_fill(~population.output_patterns(), float("inf"))
    model = pb.WorldModel.assemble(population, errors)
    covered = {k: m.individual for m in model.networks for k in m.outputs}
    assert covered[0] == 3
