import math

import torch

import pbga_torch as pb
from pbga_torch.core.genome import Population
from pbga_torch.core.variation import bernoulli_positions, geometric_gaps, reproduce
from tests.populations import random_population

ARCH = pb.Architecture(n_inputs=3, hidden=(6, 6), n_outputs=3)
NO_VARIATION = dict(crossover_rate=0.0, promoter_crossover_rate=0.0, mutation_rate=0.0, promoter_mutation_rate=0.0)


def offspring(seed: int = 0, n: int = 2000, **rates) -> tuple[Population, Population, torch.Tensor]:
    population = random_population(ARCH, 40, seed=seed)
    generator = torch.Generator().manual_seed(seed)
    parents = torch.randint(0, 40, (n, 2), generator=generator)
    config = pb.PBGAConfig(**(NO_VARIATION | rates))
    return population, reproduce(population, parents, config, generator), parents


def test_without_variation_an_offspring_is_its_first_parent():
    population, children, parents = offspring()
    assert torch.equal(children.genes, population.genes[parents[:, 0]])
    assert torch.equal(children.promoters, population.promoters[parents[:, 0]])


def unit_sources(population, children, parents) -> tuple[torch.Tensor, torch.Tensor]:
    """For offspring of distinct parents, which units came whole from the second parent
    (genes and promoter alike): ``[K, n_units]`` bool each, genes then promoters."""
    distinct = parents[:, 0] != parents[:, 1]
    first, second = parents[distinct, 0], parents[distinct, 1]
    unit = ARCH.layout.gene_unit
    genes_from_second = torch.stack(
        [
            (children.genes[distinct][:, unit == u] == population.genes[second][:, unit == u]).all(1)
            & (children.genes[distinct][:, unit == u] != population.genes[first][:, unit == u]).any(1)
            for u in range(ARCH.layout.n_units)
        ],
        1,
    )
    return genes_from_second, distinct


def test_crossover_takes_each_unit_whole_promoter_included_from_one_parent():
    population, children, parents = offspring(crossover_rate=1.0)
    from_first = children.genes == population.genes[parents[:, 0]]
    from_second = children.genes == population.genes[parents[:, 1]]
    assert (from_first | from_second).all()
    genes_from_second, distinct = unit_sources(population, children, parents)
    # Every unit's genes come whole from one parent, and its promoter from the same one.
    expected_promoters = torch.where(
        genes_from_second, population.promoters[parents[distinct, 1]], population.promoters[parents[distinct, 0]]
    )
    assert torch.equal(children.promoters[distinct], expected_promoters)
    n = genes_from_second.numel()
    assert abs(genes_from_second.float().mean() - 0.5) < 4 * math.sqrt(0.25 / n)


def test_crossover_rate_is_the_share_of_crossed_offspring():
    population, children, parents = offspring(n=4000, crossover_rate=0.3)
    genes_from_second, _ = unit_sources(population, children, parents)
    crossed = genes_from_second.any(1).float()
    # A crossed offspring takes at least one of its 27 units from the second parent,
    # except with probability 2**-27.
    assert abs(crossed.mean() - 0.3) < 4 * math.sqrt(0.3 * 0.7 / len(crossed))


def test_the_optional_promoter_crossover_crosses_promoters_alone():
    population, children, parents = offspring(promoter_crossover_rate=1.0, promoter_mutation_rate=0.0)
    assert torch.equal(children.genes, population.genes[parents[:, 0]])
    first, second = population.promoters[parents[:, 0]], population.promoters[parents[:, 1]]
    assert ((children.promoters == first) | (children.promoters == second)).all()
    differ = first != second
    share = (children.promoters == second)[differ].float().mean()
    assert abs(share - 0.5) < 4 * math.sqrt(0.25 / int(differ.sum()))


def test_mutation_rates_match_their_settings():
    population, children, parents = offspring(mutation_rate=0.2, promoter_mutation_rate=0.05, mutation_scale=0.3)
    changed = children.genes != population.genes[parents[:, 0]]
    flipped = children.promoters != population.promoters[parents[:, 0]]
    n_genes, n_promoters = changed.numel(), flipped.numel()
    assert abs(changed.float().mean() - 0.2) < 4 * math.sqrt(0.2 * 0.8 / n_genes)
    assert abs(flipped.float().mean() - 0.05) < 4 * math.sqrt(0.05 * 0.95 / n_promoters)
    steps = (children.genes - population.genes[parents[:, 0]])[changed]
    assert abs(steps.std() - 0.3) < 0.01 and abs(steps.mean()) < 0.01


def test_promoter_mutation_is_a_symmetric_flip():
    population = random_population(ARCH, 40, seed=1)
    population.promoters[:20] = True
    population.promoters[20:] = False
    generator = torch.Generator().manual_seed(1)
    parents = torch.arange(40).repeat(100)[:, None].expand(-1, 2)
    config = pb.PBGAConfig(**(NO_VARIATION | dict(promoter_mutation_rate=0.1)))
    children = reproduce(population, parents, config, generator)
    on_to_off = (~children.promoters[parents[:, 0] < 20]).float().mean()
    off_to_on = children.promoters[parents[:, 0] >= 20].float().mean()
    assert abs(on_to_off - 0.1) < 0.01 and abs(off_to_on - 0.1) < 0.01


def test_bernoulli_positions_are_independent_trials():
    generator = torch.Generator().manual_seed(2)
    n, p, repeats = 1000, 0.03, 400
    hits = torch.zeros(n)
    counts = []
    for _ in range(repeats):
        positions = bernoulli_positions(n, p, generator, torch.device("cpu"))
        assert len(positions.unique()) == len(positions) and positions.min() >= 0 and positions.max() < n
        hits[positions] += 1
        counts.append(len(positions))
    counts = torch.tensor(counts, dtype=torch.float64)
    assert abs(counts.mean() - n * p) < 4 * math.sqrt(n * p * (1 - p) / repeats)
    assert abs(counts.var() / (n * p * (1 - p)) - 1) < 0.25  # binomial spread
    # every position equally likely: first and second halves, and the last position
    assert abs(hits[: n // 2].sum() - hits[n // 2 :].sum()) < 4 * math.sqrt(hits.sum())
    assert hits[-1] > 0
    assert len(bernoulli_positions(50, 0.0, generator, torch.device("cpu"))) == 0
    assert torch.equal(bernoulli_positions(5, 1.0, generator, torch.device("cpu")), torch.arange(5))


def test_geometric_gaps_are_the_draws_of_torchs_geometric_on_the_cpu():
    # so that the faster draw leaves every seeded run as it was
    ours, torchs = torch.Generator().manual_seed(3), torch.Generator().manual_seed(3)
    for p in (0.068, 0.5, 1e-4):
        gaps = geometric_gaps(5000, p, ours, torch.device("cpu"))
        assert torch.equal(gaps, torch.empty(5000, dtype=torch.float64).geometric_(p, generator=torchs))
    assert torch.equal(ours.get_state(), torchs.get_state())


def with_scales(population: Population, scales: torch.Tensor) -> Population:
    return Population(population.arch, population.promoters, population.genes, scales)


def test_self_adaptive_offspring_mutate_with_their_inherited_scale():
    population = random_population(ARCH, 40, seed=3)
    scales = torch.logspace(-3, 0, 40)
    population = with_scales(population, scales)
    generator = torch.Generator().manual_seed(0)
    parents = torch.arange(40).repeat(50)[:, None].expand(-1, 2)  # 50 selfed offspring per parent
    config = pb.PBGAConfig(**(NO_VARIATION | dict(mutation_rate=1.0, mutation_adaptation=0.2)))
    children = reproduce(population, parents, config, generator)
    first = parents[:, 0]
    # Each offspring's scale is its parent's times a log-normal factor of spread 0.2.
    log_factor = (children.mutation_scales / scales[first]).log()
    assert abs(float(log_factor.mean())) < 0.03
    assert abs(float(log_factor.std()) - 0.2) < 0.02
    # Its genes moved by N(0, its own scale): the spread of the moves over its scale is 1.
    moves = (children.genes - population.genes[first]) / children.mutation_scales[:, None]
    assert abs(float(moves.std()) - 1.0) < 0.02


def test_crossed_offspring_take_the_geometric_mean_of_their_parents_scales():
    population = with_scales(random_population(ARCH, 2, seed=4), torch.tensor([0.01, 1.0]))
    parents = torch.tensor([[0, 1]]).expand(200, -1)
    config = pb.PBGAConfig(**(NO_VARIATION | dict(crossover_rate=1.0, mutation_adaptation=1e-9)))
    children = reproduce(population, parents, config, torch.Generator().manual_seed(0))
    torch.testing.assert_close(children.mutation_scales, torch.full((200,), 0.1))


def test_kept_individuals_are_copied_before_the_same_offspring():
    population = with_scales(random_population(ARCH, 40, seed=5), torch.logspace(-2, 0, 40))
    parents = torch.randint(0, 40, (300, 2), generator=torch.Generator().manual_seed(5))
    kept = torch.tensor([3, 17, 30])
    config = pb.PBGAConfig(crossover_rate=0.5, promoter_crossover_rate=0.3)
    alone = reproduce(population, parents, config, torch.Generator().manual_seed(0))
    after = reproduce(population, parents, config, torch.Generator().manual_seed(0), kept=kept)
    for name in ("promoters", "genes", "mutation_scales"):
        assert torch.equal(getattr(after, name)[:3], getattr(population, name)[kept])
        assert torch.equal(getattr(after, name)[3:], getattr(alone, name))
