"""Per-output neutral selection (VEGA-like) with elitism.

With n outputs there are n selection processes; process k ranks individuals by their
error on output k. An individual that expresses m >= 1 outputs takes part in each of its
m processes with weight 1/m; one that expresses none takes part in all n with weight 1/n,
ranked as the worst expresser of each output (it models nothing, so it is never better
than anyone, and it ties with everyone when the fitness is flat). Every individual thus
has total weight 1, and process k yields a share of the offspring equal to its total
weight W_k over P.

Why this is neutral: when all errors tie, a tournament returns one of its candidates
uniformly, and candidates of process k are drawn with probability weight/W_k. The
expected number of draws of individual i is then, over its processes,
sum_k (P W_k / P) * w_ik / W_k = sum_k w_ik = 1 for every i, whatever its output pattern
or its size.
"""

from __future__ import annotations

import torch


def participation_weights(output_patterns: torch.Tensor) -> torch.Tensor:
    """Weight of each individual in each output's process.

    Args:
        output_patterns: ``[P, n_outputs]`` bool.

    Returns:
        ``[P, n_outputs]`` float64: 1/m on the m outputs an individual expresses, 1/n on
        every output for an individual that expresses none.
    """
    expressed = output_patterns.to(torch.float64)
    m = expressed.sum(1, keepdim=True)
    return torch.where(m > 0, expressed / m.clamp(min=1), 1.0 / output_patterns.shape[1])


def ranking_errors(errors: torch.Tensor, output_patterns: torch.Tensor) -> torch.Tensor:
    """Errors that the processes rank by: an individual that expresses no output gets,
    on each output, the worst finite error among that output's expressers.

    Args:
        errors: ``[P, n_outputs]``, +inf where not expressed.
        output_patterns: ``[P, n_outputs]`` bool.

    Returns:
        ``[P, n_outputs]``.
    """
    finite = torch.isfinite(errors) & output_patterns
    worst = torch.where(finite, errors, -float("inf")).max(0).values
    worst = torch.where(finite.any(0), worst, float("inf"))
    null = ~output_patterns.any(1, keepdim=True)
    return torch.where(null, worst, errors)


def select_elites(
    errors: torch.Tensor, output_patterns: torch.Tensor, weights: torch.Tensor, generator: torch.Generator
) -> torch.Tensor:
    """The best expresser of every output that someone expresses.

    Ties are broken at random in proportion to the participation weight, as a tournament
    among the tied would, so elitism does not favour individuals with more outputs.

    Args:
        errors: ``[P, n_outputs]``, +inf where not expressed.
        output_patterns: ``[P, n_outputs]`` bool.
        weights: ``[P, n_outputs]`` from :func:`participation_weights`.

    Returns:
        ``[E]`` long, one index per output with at least one expresser (E <= n_outputs;
        an individual best on two outputs appears twice).
    """
    present = output_patterns.any(0)
    best = errors.masked_fill(~output_patterns, float("inf")).min(0, keepdim=True).values
    tied = output_patterns & (errors <= best)
    odds = (weights * tied).T[present]
    return torch.multinomial(odds, 1, generator=generator).squeeze(1)


def select_parents(
    errors: torch.Tensor,
    weights: torch.Tensor,
    n_offspring: int,
    tournament_size: int,
    generator: torch.Generator,
) -> torch.Tensor:
    """Two parents for each offspring, by weighted tournaments within processes.

    Each parent is chosen by a process drawn with probability W_k / sum(W) (W_k the total
    weight of process k), as the winner of a tournament among ``tournament_size``
    participants of that process drawn in proportion to their weight; the winner has the
    lowest error on the process's output, the first drawn among equals (a uniform choice,
    since draws are exchangeable). The two parents of an offspring choose their processes
    independently, so mating is panmictic: the selected of all processes form one mating
    pool, as in VEGA. (Pairing parents within a process would make mates share that
    output and skew the output patterns of the offspring.)

    Args:
        errors: ``[P, n_outputs]`` from :func:`ranking_errors`.
        weights: ``[P, n_outputs]`` from :func:`participation_weights`.

    Returns:
        parents ``[n_offspring, 2]`` long.
    """
    size = weights.shape[0]
    device = weights.device
    process = torch.multinomial(weights.sum(0), 2 * n_offspring, replacement=True, generator=generator)
    process = process.reshape(n_offspring, 2)
    # Weighted draws for all processes at once: inverse CDF over the process-major
    # concatenation of the weight columns, in float64 so that 1/m weights stay exact enough.
    cumulative = weights.T.reshape(-1).cumsum(0)
    block_end = cumulative[(process + 1) * size - 1, None]
    block_start = torch.where(process > 0, cumulative[(process * size - 1).clamp(min=0)], 0.0)[..., None]
    uniform = 1.0 - torch.rand(n_offspring, 2, tournament_size, generator=generator, device=device, dtype=torch.float64)
    target = torch.minimum(block_start + uniform * (block_end - block_start), block_end)
    flat = torch.searchsorted(cumulative, target.reshape(-1)).reshape(target.shape)
    candidates = flat - (process * size)[..., None]
    candidate_errors = errors[candidates, process[..., None]]
    winner = candidate_errors.argmin(2, keepdim=True)
    return candidates.gather(2, winner).squeeze(2)
