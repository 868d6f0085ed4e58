import io

import pytest
import torch

import pbga_torch as pb
from pbga_torch.core.express import Phenotype, memory_errors
from pbga_torch.core.genome import Population

ARCH = pb.Architecture(n_inputs=3, hidden=(5, 5), n_outputs=2)


def stream(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    generator = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 3, generator=generator)
    y = torch.stack([0.2 + 0.6 * x[:, 0] * x[:, 1], 0.5 + 0.4 * torch.sin(3 * x[:, 2])], 1)
    return x, y


def filled_memory(n: int) -> pb.ShortTermMemory:
    """A memory holding the first n pairs of :func:`stream`."""
    memory = pb.ShortTermMemory(n, 3, 2)
    memory.add(*stream(n))
    return memory


def engine_state(engine: pb.PBGA) -> dict:
    buffer = io.BytesIO()
    torch.save(engine.state_dict(), buffer)
    buffer.seek(0)
    return torch.load(buffer)


def assert_same_engine(a: pb.PBGA, b: pb.PBGA) -> None:
    assert torch.equal(a.population.promoters, b.population.promoters)
    assert torch.equal(a.population.genes, b.population.genes)
    assert torch.equal(a.errors, b.errors)
    assert a.generation == b.generation
    assert torch.equal(a.generator.get_state(), b.generator.get_state())


def online_run(
    engine: pb.PBGA, memory: pb.ShortTermMemory, x: torch.Tensor, y: torch.Tensor, start: int, stop: int
) -> None:
    """A pair arrives, then a generation, as in the MDB: the fitness changes every step."""
    for t in range(start, stop):
        memory.add(x[t], y[t])
        engine.step(memory)


def test_resumed_run_equals_uninterrupted_run():
    x, y = stream(40)
    config = pb.PBGAConfig(population=60)
    whole = pb.PBGA(ARCH, config, seed=3)
    online_run(whole, pb.ShortTermMemory(16, 3, 2, policy="diverse"), x, y, 0, 40)

    first = pb.PBGA(ARCH, config, seed=3)
    online_run(first, pb.ShortTermMemory(16, 3, 2, policy="diverse"), x, y, 0, 20)
    saved = engine_state(first)
    resumed = pb.PBGA(ARCH, config, seed=999)  # a different seed: the state must win
    resumed.load_state_dict(saved)
    assert resumed.memory is not None and len(resumed.memory) == 16
    online_run(resumed, resumed.memory, x, y, 20, 40)
    assert_same_engine(resumed, whole)
    assert torch.equal(resumed.memory.inputs, whole.memory.inputs)


def test_load_state_dict_refuses_another_architecture():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=10))
    other = pb.PBGA(pb.Architecture(3, (4,), 2), pb.PBGAConfig(population=10))
    with pytest.raises(ValueError, match="architecture 3-4-2, this one 3-5-5-2"):
        engine.load_state_dict(other.state_dict())


def test_load_state_dict_refuses_other_settings_unless_told_and_names_the_field():
    memory = filled_memory(20)
    saved = pb.PBGA(ARCH, pb.PBGAConfig(population=10, mutation_rate=0.3), seed=1)
    saved.step(memory)
    state = saved.state_dict()
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=10), seed=2)
    with pytest.raises(
        ValueError, match=r"PBGAConfig.mutation_rate=0.3, this one 0.068 \(load_state_dict\(state, strict=False\)"
    ):
        engine.load_state_dict(state)
    with pytest.raises(ValueError, match=r"PBGAConfig.dtype='float32', this one 'float64'"):
        pb.PBGA(ARCH, pb.PBGAConfig(population=10, mutation_rate=0.3, dtype="float64")).load_state_dict(state)
    engine.load_state_dict(state, strict=False)
    assert torch.equal(engine.population.genes, saved.population.genes) and engine.config.mutation_rate == 0.068


def test_a_state_without_a_memory_leaves_none_attached():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=10), seed=1)
    engine.step(filled_memory(20))
    fresh = pb.PBGA(ARCH, pb.PBGAConfig(population=10), seed=1)
    engine.load_state_dict(fresh.state_dict())
    assert engine.memory is None and engine.errors is None


def test_a_population_no_larger_than_the_outputs_is_refused_with_elitism():
    with pytest.raises(ValueError, match=r"PBGAConfig.population \(2\) must exceed the 2 outputs"):
        pb.PBGA(ARCH, pb.PBGAConfig(population=2))
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=3), seed=0)  # one offspring beside two elites
    memory = filled_memory(10)
    for _ in range(3):
        engine.step(memory)
    pb.PBGA(ARCH, pb.PBGAConfig(population=2, elitism=False), seed=0).step(memory)


def test_nan_errors_from_the_memory_are_a_clear_error_that_changes_nothing(monkeypatch):
    """NaN errors on the memory path (inputs whose weighted sums overflow to inf - inf, on
    a machine whose matmul does not saturate them first) stop the step, as NaN errors
    from a fitness function do. The evaluation is made to return one here."""
    from pbga_torch.core import engine as engine_module

    real = engine_module.memory_errors

    def with_a_nan(*args, **kwargs):
        errors = real(*args, **kwargs)
        errors[3, 1] = float("nan")
        return errors

    memory = filled_memory(10)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20), seed=0)
    engine.step(memory)
    before = engine_state(engine)
    monkeypatch.setattr(engine_module, "memory_errors", with_a_nan)
    with pytest.raises(ValueError, match=r"the memory gave NaN errors for individuals \[3\]"):
        engine.step(memory)
    after = engine_state(engine)
    assert all(torch.equal(after[k], before[k]) for k in ("promoters", "genes", "errors", "generator"))


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_a_memory_on_another_device_is_moved_to_the_engines():
    memory = filled_memory(20)  # on the CPU
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20), seed=0, device="cuda")
    engine.step(memory)
    assert engine.errors.device.type == "cuda" and torch.isfinite(engine.errors).any()


def test_a_memory_in_another_dtype_is_cast_not_refused():
    memory = pb.ShortTermMemory(10, 3, 2, dtype=torch.float64)
    memory.add(*stream(10))
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20), seed=0)
    engine.step(memory)
    assert engine.errors.dtype == torch.float32 and torch.isfinite(engine.errors).any()


def test_errors_belong_to_the_population_after_a_step():
    memory = filled_memory(50)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=80), seed=0)
    for _ in range(3):
        engine.step(memory)
        recomputed = engine.evaluate(memory)
        torch.testing.assert_close(engine.errors, recomputed)


def test_elites_survive_unchanged_and_are_re_evaluated_on_the_memory_as_it_is_now():
    x, y = stream(60)
    memory = pb.ShortTermMemory(30, 3, 2)
    memory.add(x[:30], y[:30])
    # evolution alone: with refinement an elite is kept, then refined (tests/core/test_refinement.py)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=80, refinement_steps=0), seed=1)
    engine.step(memory)
    patterns = engine.population.output_patterns()
    best = torch.unique(engine.errors.argmin(0))  # one copy of each distinct elite, in index order
    best_genes = engine.population.genes[best].clone()
    best_promoters = engine.population.promoters[best].clone()
    memory.add(x[30:], y[30:])  # the fitness changes
    engine.step(memory)
    assert torch.equal(engine.population.genes[: len(best)], best_genes)
    assert torch.equal(engine.population.promoters[: len(best)], best_promoters)
    torch.testing.assert_close(engine.errors, engine.evaluate(memory))
    assert patterns.any(0).all()


def test_errors_fall_on_a_learnable_memory():
    memory = filled_memory(100)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=100), seed=4)
    first = engine.step(memory).best_error
    for _ in range(80):
        last = engine.step(memory).best_error
    assert (last < 0.7 * first).all(), (first, last)


def test_a_fitness_function_receives_the_phenotype_and_patterns():
    seen = {}

    def fitness(phenotype: Phenotype, patterns: torch.Tensor) -> torch.Tensor:
        seen["predictions"] = phenotype(torch.zeros(4, 3))
        seen["patterns"] = patterns
        return torch.ones(len(phenotype), 2)

    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    engine.step(fitness)
    assert seen["predictions"].shape == (12, 4, 2)
    assert torch.equal(seen["patterns"], engine.population.output_patterns())
    patterns = engine.population.output_patterns()
    assert torch.isinf(engine.errors[~patterns]).all() and (engine.errors[patterns] == 1).all()


@pytest.mark.parametrize(
    "fitness, error, message",
    [
        (lambda ph, pat: torch.zeros(len(ph), 3), ValueError, r"errors of shape \[12, 2\], got \[12, 3\]"),
        (lambda ph, pat: [0.0] * 12, ValueError, r"errors of shape \[12, 2\], got list"),
        (lambda ph, pat: torch.full((len(ph), 2), float("nan")), ValueError, "returned NaN errors"),
        ("not a fitness", TypeError, "fitness must be a ShortTermMemory or a callable, got str"),
    ],
)
def test_a_bad_fitness_is_refused_and_changes_nothing(fitness, error, message):
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    engine.step(lambda ph, pat: torch.rand(len(ph), 2, generator=torch.Generator().manual_seed(0)))
    before = engine_state(engine)
    with pytest.raises(error, match=message):
        engine.step(fitness)
    after = engine_state(engine)
    for key in ("promoters", "genes", "errors", "generator"):
        assert torch.equal(after[key], before[key]), key
    assert after["generation"] == before["generation"] == 1


@pytest.mark.parametrize(
    "memory, message",
    [
        (pb.ShortTermMemory(5, 3, 2), "the short-term memory is empty"),
        (pb.ShortTermMemory(5, 4, 2), "memory pairs are 4 -> 2 but the architecture is 3 -> 2"),
    ],
)
def test_an_unusable_memory_is_refused(memory, message):
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    if memory.n_inputs == 4:
        memory.add(torch.zeros(4), torch.zeros(2))
    with pytest.raises(ValueError, match=message):
        engine.step(memory)
    assert engine.errors is None and engine.generation == 0 and engine.memory is None


def test_same_seed_same_run_and_different_seed_different_run():
    memory = filled_memory(30)
    runs = []
    for seed in (7, 7, 8):
        engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30), seed=seed)
        for _ in range(5):
            engine.step(memory)
        runs.append(engine.population.genes)
    assert torch.equal(runs[0], runs[1]) and not torch.equal(runs[0], runs[2])


def test_decomposition_on_outputs_of_disjoint_inputs_reaches_a_low_error():
    """Output 0 depends on inputs 0-1 only, output 1 on inputs 2-3 only. The world model
    must close 90% of the gap between the constant predictor (error = variance) and an
    Adam-trained MLP of the same maximum size (4-8-8-2), on every output."""
    generator = torch.Generator().manual_seed(0)
    x = torch.rand(200, 4, generator=generator)
    y = torch.stack([torch.sigmoid(4 * (x[:, 0] - x[:, 1])), 0.2 + 0.6 * x[:, 2] * x[:, 3]], 1)

    torch.manual_seed(0)
    mlp = torch.nn.Sequential(
        torch.nn.Linear(4, 8),
        torch.nn.Sigmoid(),
        torch.nn.Linear(8, 8),
        torch.nn.Sigmoid(),
        torch.nn.Linear(8, 2),
        torch.nn.Sigmoid(),
    )
    optimizer = torch.optim.Adam(mlp.parameters(), lr=0.02)
    for _ in range(1500):
        optimizer.zero_grad()
        (mlp(x) - y).square().mean().backward()
        optimizer.step()
    with torch.no_grad():
        mlp_error = (mlp(x) - y).square().mean(0)
    variance = y.var(0, unbiased=False)
    threshold = mlp_error + 0.1 * (variance - mlp_error)

    memory = pb.ShortTermMemory(200, 4, 2)
    memory.add(x, y)
    engine = pb.PBGA(pb.Architecture(4, (8, 8), 2), pb.PBGAConfig(population=300), seed=0)
    for _ in range(200):
        engine.step(memory)
    model = engine.world_model()
    with torch.no_grad():
        error = (model(x) - y).square().mean(0)
    assert (error < threshold).all(), (error, threshold)
    # Disjoint inputs: one module per output (seeds 0-2 all split so, e.g. 4-5-4-1, 4-4-5-1).
    assert [list(m.outputs) for m in model.networks] == [[0], [1]], model.describe()
    assert all(line.startswith("4-") and line.split(" ->")[0].endswith("-1") for line in model.describe())


def test_single_objective_selection_ranks_each_individual_by_its_best_error():
    """With one score copied to every column, single-objective selection is one process:
    the best individual is kept as the elite whatever outputs it expresses, and an
    individual expressing nothing is null; on one output it is per-output selection."""
    arch = pb.Architecture(2, (3,), 2)
    config = pb.PBGAConfig(population=40, selection="single_objective")
    engine = pb.PBGA(arch, config, seed=0)

    def one_score(phenotype, output_patterns):
        score = torch.arange(len(phenotype), dtype=torch.float32)[:, None]
        return score.expand(-1, 2)

    engine.step(one_score)
    expressers = engine.population.output_patterns().any(1).nonzero().squeeze(1)
    best = engine.population.genes[expressers[0]].clone()
    engine.step(one_score)
    assert any(torch.equal(best, genes) for genes in engine.population.genes)
    assert (engine.population.genes == best).all(1).sum() >= 1

    single, per_output = (
        pb.PBGA(pb.Architecture(2, (3,), 1), pb.PBGAConfig(population=40, selection=s), seed=5)
        for s in ("single_objective", "per_output")
    )
    memory = pb.ShortTermMemory(20, 2, 1)
    memory.add(torch.rand(20, 2, generator=torch.Generator().manual_seed(0)), torch.rand(20, 1))
    for _ in range(3):
        single.step(memory), per_output.step(memory)
    assert torch.equal(single.population.genes, per_output.population.genes)


def test_self_adaptive_mutation_scales_shrink_as_the_models_converge():
    # Selection keeps the offspring whose small steps kept them near their parents' good
    # genes, so on a task the models converge on the median scale falls. Offspring that
    # ignored their inherited scale would leave it to drift, and the median would stay
    # near its start (the failing variant this test was checked against).
    config = pb.PBGAConfig(population=100, mutation_adaptation=0.3, mutation_scale=0.5)
    engine = pb.PBGA(ARCH, config, seed=0)
    memory = filled_memory(40)
    for _ in range(150):
        stats = engine.step(memory)
    assert stats.mutation_scale < 0.2
    assert engine.population.mutation_scales.shape == (100,)


def test_self_adaptive_scales_are_saved_and_refused_by_an_engine_without_them():
    config = pb.PBGAConfig(population=30, mutation_adaptation=0.3)
    memory = filled_memory(20)
    whole = pb.PBGA(ARCH, config, seed=1)
    first = pb.PBGA(ARCH, config, seed=1)
    for _ in range(6):
        whole.step(memory)
    for _ in range(3):
        first.step(memory)
    resumed = pb.PBGA(ARCH, config, seed=5)
    resumed.load_state_dict(engine_state(first))
    for _ in range(3):
        resumed.step(memory)
    assert torch.equal(resumed.population.mutation_scales, whole.population.mutation_scales)
    assert torch.equal(resumed.population.genes, whole.population.genes)
    plain = pb.PBGA(ARCH, pb.PBGAConfig(population=30, mutation_adaptation=0.0), seed=1)
    with pytest.raises(ValueError, match="mutation_adaptation"):
        plain.load_state_dict(engine_state(first), strict=False)


def refined_engine(seed: int) -> pb.PBGA:
    """An engine with every part of a state: a memory, errors, Adam's state, mutation scales."""
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12, refinement_steps=2), seed=seed)
    memory = pb.ShortTermMemory(8, 3, 2)
    memory.add(*stream(8, seed))
    engine.step(memory)
    engine.step(memory)
    return engine


def broken(state: dict, path: str, value: object = KeyError) -> dict:
    """``state`` with the entry at ``path`` (``"memory.inputs"``) removed (KeyError) or
    replaced by ``value``."""
    *parents, key = path.split(".")
    node = state
    for parent in parents:
        node = node[parent]
    if value is KeyError:
        del node[key]
    else:
        node[key] = value
    return state


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("genes", KeyError, "the saved engine state has no genes"),
        ("promoters", KeyError, "the saved engine state has no promoters"),
        ("generator", KeyError, "the saved engine state has no generator"),
        ("memory", KeyError, "the saved engine state has no memory"),
        ("arch", KeyError, "the saved engine state has no arch"),
        ("arch.hidden", KeyError, "the saved engine state has no arch.hidden"),
        ("adam.first", KeyError, "the saved engine state has no adam.first"),
        ("memory.inputs", KeyError, "the saved engine state has no memory.inputs"),
        ("genes", [[0.0]], "the saved engine state's genes must be a Tensor, got list"),
        (
            "genes",
            torch.zeros(12, 3),
            r"genes must be a floating-point tensor of shape \[12, 74\], got float32 \[12, 3\]",
        ),
        ("promoters", torch.zeros(12, 12), r"promoters must be a bool tensor of shape \[12, 12\], got float32"),
        ("errors", torch.zeros(12, 3), r"errors must be a floating-point tensor of shape \[12, 2\]"),
        ("generator", torch.zeros(3, dtype=torch.uint8), r"generator must be a uint8 tensor of shape \[5056\]"),
        ("generation", "3", r"generation must be an integer >= 0, got '3'"),
        ("config", None, "the saved engine state's config must be a dict, got NoneType"),
        ("memory", [], "the saved engine state's memory must be None or a dict, got list"),
        ("memory.inputs", torch.zeros(8, 4), r"memory.inputs must be a floating-point tensor of shape \[8, 3\]"),
        ("memory.size", 9, r"memory.size must be an integer in \[0, 8\], got 9"),
        ("memory.n_inputs", 4, "the saved memory's pairs are 4 -> 2 but the architecture is 3 -> 2"),
        ("memory.capacity", 9, "saved memory has capacity=9, this one 8"),
        ("adam.steps", torch.zeros(11), r"adam.steps must be a floating-point tensor of shape \[12\]"),
    ],
)
def test_a_state_with_a_missing_or_wrong_key_is_refused_naming_it_and_changes_nothing(path, value, message):
    engine = refined_engine(seed=1)
    before = engine_state(engine)
    memory = engine.memory.inputs.clone()
    state = broken(engine_state(refined_engine(seed=2)), path, value)
    with pytest.raises(ValueError, match=message):
        engine.load_state_dict(state)
    after = engine_state(engine)
    for key in ("promoters", "genes", "errors", "generator", "mutation_scales"):
        assert torch.equal(after[key], before[key]), key
    assert after["generation"] == before["generation"]
    assert all(torch.equal(after["adam"][k], before["adam"][k]) for k in before["adam"])
    assert torch.equal(engine.memory.inputs, memory)


def test_a_state_that_is_not_a_dict_is_refused():
    with pytest.raises(ValueError, match="the saved engine state must be a dict, got list"):
        pb.PBGA(ARCH, pb.PBGAConfig(population=10)).load_state_dict([])


def five_to_three(n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Pairs of a 5-input, 3-output task, targets in [0, 1]."""
    generator = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 5, generator=generator)
    y = torch.stack(
        [
            torch.sigmoid(3 * (x[:, 0] - x[:, 1]) * x[:, 2]),
            0.5 + 0.4 * torch.sin(4 * x[:, 3] + x[:, 4]),
            0.2 + 0.6 * x[:, 0] * x[:, 4],
        ],
        1,
    )
    return x, y


def world_model_errors(engine: pb.PBGA, x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``[n_outputs]`` MSE of ``engine.world_model()`` on the pairs."""
    with torch.no_grad():
        return (engine.world_model()(x) - y).square().mean(0)


@pytest.mark.parametrize(
    ("task", "settings"),
    [
        ("five_to_three", dict(population=100, refinement_rate=0.05)),
        ("five_to_three", dict(population=100, refined="population", refinement_rate=0.05)),
        ("five_to_three", dict(population=100, inheritance="baldwinian", refinement_rate=0.05)),
        ("stream", dict(population=60, refinement_rate=0.05)),
        ("stream", dict(population=60, refinement_rate=0.05, validation_share=0.25)),
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_on_a_fixed_memory_the_best_error_of_each_output_never_rises(task, settings, seed):
    x, y = five_to_three(150, seed) if task == "five_to_three" else stream(150, seed)
    memory = pb.ShortTermMemory(len(x), x.shape[1], y.shape[1])
    memory.add(x, y)
    arch = pb.Architecture(n_inputs=x.shape[1], hidden=(6, 6), n_outputs=y.shape[1])
    engine = pb.PBGA(arch, pb.PBGAConfig(**settings), seed=seed)
    engine.step(memory)
    best, model = engine.best_errors.diagonal().clone(), world_model_errors(engine, x, y)
    for _ in range(12):
        engine.step(memory)
        assert (engine.best_errors.diagonal() <= best).all(), (engine.generation, engine.best_errors.diagonal(), best)
        now = world_model_errors(engine, x, y)
        if "validation_share" not in settings:  # chosen on every pair: its error on them is the best's
            assert (now <= model * (1 + 1e-5)).all(), (engine.generation, now, model)
            torch.testing.assert_close(now, engine.best_errors.diagonal(), rtol=1e-4, atol=1e-7)
        best, model = engine.best_errors.diagonal().clone(), now
    assert (engine.best_errors.diagonal() <= engine.errors.min(0).values * (1 + 1e-6)).all() or (
        "validation_share" in settings
    )


def test_the_best_so_far_is_re_scored_on_the_memory_as_it_is_now():
    x, y = stream(60)
    memory = pb.ShortTermMemory(20, 3, 2)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=40, refinement_steps=5), seed=4)
    for t in range(30):
        memory.add(x[t], y[t])
        engine.step(memory)
        expected = memory_errors_of(engine.best, engine)
        torch.testing.assert_close(engine.best_errors, expected, rtol=1e-5, atol=1e-7)
        # each output's module is at least as good as anyone's now
        assert (engine.best_errors.diagonal() <= engine.errors.min(0).values * (1 + 1e-5) + 1e-7).all()


def memory_errors_of(population: Population, engine: pb.PBGA) -> torch.Tensor:
    return memory_errors(population, *engine.memory_pairs(engine.memory), 2**30)


def test_the_world_model_is_made_of_the_best_and_its_individuals_are_rows_of_it():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30, refinement_steps=2), seed=0)
    engine.step(filled_memory(20))
    model = engine.world_model()
    for network in model.networks:
        assert all(engine.best.output_patterns()[network.individual, k] for k in network.outputs)
        assert all(engine.best_errors[network.individual, k] == engine.best_errors[k, k] for k in network.outputs)


def test_a_fitness_function_step_keeps_no_best_and_assembles_the_population():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    engine.step(filled_memory(10))
    assert engine.best is not None
    engine.step(lambda ph, pat: torch.rand(len(ph), 2, generator=torch.Generator().manual_seed(0)))
    assert engine.best is None and engine.best_errors is None
    best = engine.errors.argmin(0).tolist()
    assert sorted(set(engine.world_model().individuals)) == sorted(set(best))


def test_the_best_so_far_is_saved_and_resumed_exactly():
    x, y = stream(30)
    config = pb.PBGAConfig(population=30, refinement_steps=3, validation_share=0.2)
    whole = pb.PBGA(ARCH, config, seed=5)
    online_run(whole, pb.ShortTermMemory(12, 3, 2), x, y, 0, 30)
    first = pb.PBGA(ARCH, config, seed=5)
    online_run(first, pb.ShortTermMemory(12, 3, 2), x, y, 0, 15)
    resumed = pb.PBGA(ARCH, config, seed=1)
    saved = io.BytesIO()
    torch.save(first.state_dict(), saved)
    saved.seek(0)
    resumed.load_state_dict(torch.load(saved, weights_only=True))
    online_run(resumed, resumed.memory, x, y, 15, 30)
    assert torch.equal(resumed.best.genes, whole.best.genes)
    assert torch.equal(resumed.best_errors, whole.best_errors)


def test_a_refinement_that_is_not_finite_is_discarded(monkeypatch):
    from pbga_torch.core import engine as engine_module

    real = engine_module.refine

    def diverging(population, *args):
        genes, errors, ended = real(population, *args)
        genes[0, 0] = float("nan")  # the first refined individual's descent diverged
        errors[1] = torch.where(torch.isfinite(errors[1]), float("inf"), errors[1])  # the second's error overflowed
        return genes, errors, ended

    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20, refinement_steps=2, refined="population"), seed=0)
    memory = filled_memory(10)
    engine.step(memory)
    monkeypatch.setattr(engine_module, "refine", diverging)
    engine.step(memory)
    assert torch.isfinite(engine.population.genes).all()
    unrefined = engine.evaluate(memory)
    assert torch.equal(engine.errors[:2], unrefined[:2])  # kept as they were
    patterns = engine.population.output_patterns()
    assert torch.isfinite(engine.errors[patterns]).all()


def test_a_memory_whose_values_are_not_finite_in_the_genes_dtype_is_refused_and_changes_nothing():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12, scaling="memory"), seed=0)
    memory = pb.ShortTermMemory(4, 3, 2, dtype=torch.float64, scaled=True)
    memory.add(
        torch.rand(4, 3, dtype=torch.float64), torch.tensor([[0.0, 1e39], [0, 1], [1, 0], [2, 3]], dtype=torch.float64)
    )
    with pytest.raises(ValueError, match=r"the memory's targets hold values that are not finite as torch.float32"):
        engine.step(memory)
    assert engine.errors is None and engine.generation == 0


def test_targets_outside_the_unit_range_are_refused_without_scaling():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    memory = pb.ShortTermMemory(4, 3, 2, scaled=True)
    memory.add(torch.rand(4, 3), torch.tensor([[0.0, 1.5], [0, 1], [1, 0], [0.5, 0.5]]))
    with pytest.raises(ValueError, match=r"targets outside \[0, 1\].*\[\[0, 1\]\].*scaling=\"memory\""):
        engine.step(memory)


def test_a_fitness_function_step_after_a_memory_is_not_scaled():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12, scaling="memory"), seed=0)
    memory = pb.ShortTermMemory(10, 3, 2, scaled=True)
    memory.add(torch.rand(10, 3) * 50, torch.rand(10, 2) * 20)
    engine.step(memory)
    assert engine.scaling is not None
    engine.step(lambda ph, pat: torch.rand(len(ph), 2, generator=torch.Generator().manual_seed(0)))
    assert engine.scaling is None
    assert isinstance(engine.world_model(), pb.WorldModel)


@pytest.mark.parametrize(
    ("errors", "message"),
    [
        (torch.zeros(12, 2, dtype=torch.long), "returned errors of dtype int64: they must be real floats"),
        (torch.zeros(12, 2, dtype=torch.bool), "returned errors of dtype bool"),
        (torch.zeros(12, 2, dtype=torch.complex64), "returned errors of dtype complex64"),
        (torch.tensor([[0.0, 1.0]] * 11 + [[float("-inf"), 0.0]]), r"returned negative errors for individuals \[11\]"),
        (torch.tensor([[0.0, -1e-3]] * 2 + [[0.0, 1.0]] * 10), r"returned negative errors for individuals \[0, 1\]"),
    ],
)
def test_bad_errors_from_a_fitness_function_are_refused_naming_what(errors, message):
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    with pytest.raises(ValueError, match=message):
        engine.step(lambda ph, pat: errors)
    assert engine.errors is None and engine.generation == 0


def test_errors_from_a_fitness_function_keep_their_precision():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=20), seed=0)
    errors = 1 + 1e-9 * torch.arange(20, dtype=torch.float64)[:, None].expand(20, 2)
    engine.step(lambda ph, pat: errors)
    patterns = engine.population.output_patterns()
    assert engine.errors.dtype == torch.float64
    assert torch.equal(engine.errors[patterns], errors[patterns])


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_errors_from_a_fitness_function_are_moved_to_the_engines_device():
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0, device="cuda")
    engine.step(lambda ph, pat: torch.ones(12, 2))
    assert engine.errors.device.type == "cuda"


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("generator", torch.zeros(5056, dtype=torch.uint8), "generator is not a state of a cpu generator"),
        ("errors", torch.zeros(5, 2), r"errors must be a floating-point tensor of shape \[12, 2\], got float32 \[5"),
        ("errors", torch.full((12, 2), float("nan")), "errors hold NaN errors"),
        ("errors", torch.full((12, 2), -1.0), "errors hold negative errors"),
        ("memory.targets", torch.zeros(8, 3), r"memory.targets must be a floating-point tensor of shape \[8, 2\]"),
        ("memory.targets", torch.full((8, 2), 2.0), r"memory.targets must lie in \[0, 1\]"),
        ("memory.inputs", torch.full((8, 3), float("nan")), "memory.inputs hold values that are not finite"),
        ("memory.scaled", KeyError, "the saved engine state has no memory.scaled"),
        ("best", KeyError, "the saved engine state has no best"),
        ("best.genes", torch.zeros(3, 74), r"best.genes must be a floating-point tensor of shape \[2, 74\]"),
        ("best.errors", torch.full((2, 2), -1.0), "best.errors hold negative errors"),
    ],
)
def test_a_state_with_a_wrong_value_is_refused_before_anything_changes(path, value, message):
    engine = refined_engine(seed=1)
    before = engine_state(engine)
    memory = engine.memory.state_dict()
    state = broken(engine_state(refined_engine(seed=2)), path, value)
    with pytest.raises(ValueError, match=message):
        engine.load_state_dict(state)
    after = engine_state(engine)
    for key in ("promoters", "genes", "errors", "generator", "mutation_scales"):
        assert torch.equal(after[key], before[key]), key
    assert all(torch.equal(after["best"][k], before["best"][k]) for k in ("promoters", "genes", "errors"))
    assert all(torch.equal(engine.memory.state_dict()[k], memory[k]) for k in ("inputs", "targets", "stamps"))


def test_a_fresh_engine_refusing_a_state_keeps_its_generator_and_population():
    fresh = pb.PBGA(ARCH, pb.PBGAConfig(population=12, refinement_steps=2), seed=1)
    genes, generator = fresh.population.genes.clone(), fresh.generator.get_state()
    state = broken(engine_state(refined_engine(seed=2)), "generator", torch.zeros(5056, dtype=torch.uint8))
    with pytest.raises(ValueError, match="generator"):
        fresh.load_state_dict(state)
    assert torch.equal(fresh.population.genes, genes) and torch.equal(fresh.generator.get_state(), generator)
    assert fresh.memory is None and fresh.errors is None


def test_validation_pairs_are_held_out_of_the_fitting_and_choose_the_best():
    memory = filled_memory(20)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=30, refinement_steps=2, validation_share=0.25), seed=0)
    engine.step(memory)
    held_out = memory.held_out(0.25)
    assert held_out.sum() == 5
    fitted, validation = engine.memory_pairs(memory), engine.validation_pairs(memory)
    assert torch.equal(fitted[0], memory.inputs[~held_out]) and torch.equal(validation[1], memory.targets[held_out])
    torch.testing.assert_close(engine.errors, memory_errors(engine.learned, *fitted, 2**30))
    torch.testing.assert_close(engine.best_errors, memory_errors(engine.best, *validation, 2**30))


def test_without_a_validation_share_every_pair_is_fitted():
    memory = filled_memory(20)
    engine = pb.PBGA(ARCH, pb.PBGAConfig(population=12), seed=0)
    assert engine.validation_pairs(memory) is None
    assert torch.equal(engine.memory_pairs(memory)[0], memory.inputs)
    one = pb.ShortTermMemory(5, 3, 2)
    one.add(*stream(1))
    assert pb.PBGA(ARCH, pb.PBGAConfig(population=12, validation_share=0.5)).validation_pairs(one) is None
