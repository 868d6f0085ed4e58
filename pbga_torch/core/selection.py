"""Per-output neutral selection (VEGA-like) with elitism.

With n outputs there are n selection processes; process k ranks individuals by their
error on output k. An individual that expresses m >= 1 outputs takes part in each of its
m processes with weight 1/m; one that expresses none (a *null* individual) takes part in
all n with weight 1/n, ranked as the worst expresser of each output (it models nothing,
so it is never better than anyone, and it ties with everyone when the fitness is flat).
Every individual thus has total weight 1; W_k is the total weight of process k, and
sum_k W_k = P.

A generation of P individuals is E elites and P - E offspring of two parents each. Count
*shares* of the next generation: an offspring gives half a share to each parent (every
operator is symmetric between the parents), an elite copy a whole share to itself, so
there are 2P half-shares in all. Process k owns 2 W_k of them:

- **Elites.** The elite of output k is its best expresser, ties broken by lot in
  proportion to the weight. It is charged to process k: 2 half-shares. An individual that
  is the elite of c outputs is kept once and charged 2 / c to each (:func:`select_elites`).
- **Parents.** Process k makes q_k = 2 W_k - 2 a_k parent draws (a_k its elite charge, in
  [0, 1]); the q_k are rounded to integers by systematic sampling, so each count is its
  q_k in expectation and within one of it (stratified counts, no multinomial noise), and
  the draws are shuffled into pairs, so the two parents of an offspring come from
  processes chosen independently (panmictic mating). Each draw is a tournament among
  ``tournament_size`` candidates of process k drawn in proportion to their *candidate
  weight*: w_ik, scaled by (1 - a_k / V_k) for the expressers of output k, where V_k is
  their total weight (:func:`charged_draws`).

Why the whole generation is neutral. Under a flat fitness every tournament returns one
of its candidates uniformly, so a draw of process k lands on individual i with
probability v_ik / sum_j v_jk (v the candidate weight), and the elite of k is an
expresser i with probability w_ik / V_k. Write W'_k = W_k - a_k for the total candidate
weight. For an expresser of output k, process k gives it on average

    q_k w_ik (1 - a_k / V_k) / W'_k + 2 a_k w_ik / V_k = 2 w_ik (1 - a_k / V_k) + 2 a_k w_ik / V_k = 2 w_ik

half-shares, and a null individual gets q_k w_ik / W'_k = 2 w_ik: the same 2 w_ik. Summed
over its processes, every individual expects sum_k 2 w_ik = 2 half-shares, one whole
individual in the next generation, whatever its output pattern or its size; variation is
symmetric between on and off, so the expected promoter frequencies do not move. (The
elite takes a whole share from expressers only, which the candidate weights hand back to
the null individuals; without that, elitism alone would lift the output promoters above
0.5: see docs/experiments/neutrality.md.) Two approximations, both of the order of a duplicate elite: a share
shifts when one individual is the elite of several outputs, and q_k and the candidate
weights are clamped at 0 in the degenerate case W_k < a_k (a process of total weight
below one). ``tests/core/test_selection.py`` measures the neutrality at the defaults.
"""

from __future__ import annotations

from dataclasses import dataclass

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
    on each output, the worst error among that output's expressers (+inf included, so
    it never outranks an expresser whose error a fitness function made infinite).

    Args:
        errors: ``[P, n_outputs]``, +inf where not expressed.
        output_patterns: ``[P, n_outputs]`` bool.

    Returns:
        ``[P, n_outputs]``.
    """
    worst = torch.where(output_patterns, errors, -float("inf")).max(0).values
    worst = torch.where(output_patterns.any(0), worst, float("inf"))
    null = ~output_patterns.any(1, keepdim=True)
    return torch.where(null, worst, errors)


@dataclass(frozen=True)
class Elites:
    """The individuals kept unchanged, and what they cost each process.

    Attributes:
        indices: ``[E]`` long, distinct individuals, increasing.
        charge: ``[n_outputs]`` float64, a_k: the elite copies charged to process k
            (1 for an output whose elite is the elite of no other output, 1/c for each of
            the c outputs of an individual that is the elite of c; 0 where nobody
            expresses the output or elitism is off).
    """

    indices: torch.Tensor
    charge: torch.Tensor

    @classmethod
    def none(cls, n_outputs: int, device: torch.device) -> Elites:
        return cls(
            torch.empty(0, dtype=torch.long, device=device), torch.zeros(n_outputs, dtype=torch.float64, device=device)
        )


def select_elites(
    errors: torch.Tensor, output_patterns: torch.Tensor, weights: torch.Tensor, generator: torch.Generator
) -> Elites:
    """The best expresser of every output that someone expresses, each kept once.

    Ties are broken at random in proportion to the participation weight, as a tournament
    among the tied would.

    Args:
        errors: ``[P, n_outputs]``, +inf where not expressed.
        output_patterns: ``[P, n_outputs]`` bool.
        weights: ``[P, n_outputs]`` from :func:`participation_weights`.
    """
    present = output_patterns.any(0)
    best = errors.masked_fill(~output_patterns, float("inf")).min(0, keepdim=True).values
    tied = output_patterns & (errors <= best)
    cumulative = (weights * tied).T[present].cumsum(1)  # [outputs expressed, P]
    target = 1.0 - torch.rand(len(cumulative), 1, generator=generator, device=errors.device, dtype=torch.float64)
    picks = torch.searchsorted(cumulative, target * cumulative[:, -1:]).squeeze(1)
    indices, inverse, counts = torch.unique(picks, return_inverse=True, return_counts=True)
    charge = torch.zeros(output_patterns.shape[1], dtype=torch.float64, device=errors.device)
    charge[present] = 1.0 / counts[inverse].to(torch.float64)
    return Elites(indices, charge)


def charged_draws(
    weights: torch.Tensor, output_patterns: torch.Tensor, charge: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """The candidate weights and the parent draws of every process, once the elites
    are charged (see the module docstring).

    Args:
        weights: ``[P, n_outputs]`` from :func:`participation_weights`.
        output_patterns: ``[P, n_outputs]`` bool.
        charge: ``[n_outputs]`` from :class:`Elites`.

    Returns:
        candidate weights ``[P, n_outputs]`` and draws q ``[n_outputs]`` (real numbers
        summing to 2 (P - sum(charge)) outside degenerate cases), both float64.
    """
    expresser_weight = (weights * output_patterns).sum(0)
    scale = (1.0 - charge / expresser_weight.clamp(min=torch.finfo(torch.float64).tiny)).clamp(min=0.0)
    candidate = torch.where(output_patterns, weights * scale, weights)
    draws = (2.0 * weights.sum(0) - 2.0 * charge).clamp(min=0.0)
    return candidate, torch.where(candidate.sum(0) > 0, draws, 0.0)


def select_parents(
    errors: torch.Tensor,
    candidate_weights: torch.Tensor,
    draws: torch.Tensor,
    n_offspring: int,
    tournament_size: int,
    generator: torch.Generator,
) -> torch.Tensor:
    """Two parents for each offspring, by weighted tournaments within processes.

    Process k makes ``round(draws_k)`` of the ``2 n_offspring`` draws, rounded by
    systematic sampling (``draws`` are rescaled to sum to ``2 n_offspring`` first); the
    draws are shuffled into pairs. Each draw is the winner of a tournament among
    ``tournament_size`` participants of its process drawn in proportion to their
    candidate weight; the winner has the lowest error on the process's output, the
    first drawn among equals (a uniform choice, since draws are exchangeable).

    The winner is sampled directly, not by drawing the T participants: rank the
    process's participants by error and group those that tie into *levels*. The winner's
    level L is the lowest of T independent levels, so P(L <= l) = 1 - (1 - G(l))^T, G(l)
    the share of the candidate weight in levels <= l: L is the level where G first
    reaches 1 - (1 - r)^(1/T), r uniform. Inside it the first drawn of its members wins,
    one in proportion to its weight. The two draws give the same distribution as the T
    draws, at a cost that does not grow with T.

    Args:
        errors: ``[P, n_outputs]`` from :func:`ranking_errors`.
        candidate_weights: ``[P, n_outputs]`` and draws ``[n_outputs]`` from
            :func:`charged_draws`.

    Returns:
        parents ``[n_offspring, 2]`` long.
    """
    size = candidate_weights.shape[0]
    device = candidate_weights.device
    total = 2 * n_offspring
    if total == 0:
        return torch.empty(0, 2, dtype=torch.long, device=device)
    process = draw_processes(draws, total, generator)
    # Every process's participants in order of error, concatenated process-major, with
    # the cumulative candidate weight in float64 so that 1/m weights stay exact enough.
    # (index_select rather than indexing throughout: the same, faster on the CPU.)
    ranked, order = errors.T.sort(1)  # [n_outputs, P] each
    ranked = ranked.reshape(-1)
    weight = candidate_weights.T.gather(1, order).reshape(-1)
    cumulative = weight.cumsum(0)
    before = cumulative - weight
    first = torch.ones_like(ranked, dtype=torch.bool)  # the first position of each level
    torch.ne(ranked[1:], ranked[:-1], out=first[1:])
    first[::size] = True  # a level never spans two processes
    level_of = first.cumsum(0).sub_(1)
    level_start = before[first]
    level_end = torch.cat([level_start[1:], cumulative[-1:]])
    block_start, block_end = before[::size], cumulative[size - 1 :: size]  # [n_outputs]
    uniform = 1.0 - torch.rand(2, total, generator=generator, device=device, dtype=torch.float64)
    share = 1.0 - (1.0 - uniform[0]).pow_(1.0 / tournament_size)
    level = level_of.index_select(0, positions_at(cumulative, block_start, block_end, process, share, size))
    position = positions_at(cumulative, level_start, level_end, level, uniform[1], 0)
    return order.reshape(-1).index_select(0, position).reshape(n_offspring, 2)


def draw_processes(draws: torch.Tensor, total: int, generator: torch.Generator) -> torch.Tensor:
    """The process of each of ``total`` draws, in random order ``[total]``: process k makes
    ``draws_k`` ``[n_outputs]`` of them (rescaled to sum to ``total``), rounded by
    systematic sampling."""
    device = draws.device
    cumulative_draws = (draws * (total / draws.sum())).cumsum(0)
    cumulative_draws[-1] = total
    offset = 1.0 - torch.rand(1, generator=generator, device=device, dtype=torch.float64)
    points = torch.ceil(cumulative_draws - offset).clamp(min=0).long()
    counts = torch.diff(points, prepend=points.new_zeros(1))
    labels = torch.repeat_interleave(counts)  # counts[k] times k, for each process k
    return labels.index_select(0, torch.randperm(total, generator=generator, device=device))


def positions_at(
    cumulative: torch.Tensor,
    starts: torch.Tensor,
    ends: torch.Tensor,
    interval: torch.Tensor,
    share: torch.Tensor,
    stride: int,
) -> torch.Tensor:
    """The positions ``[D]`` whose weight covers the point at ``share`` ``[D]`` (in (0, 1])
    of each interval ``[starts, ends]`` of ``cumulative`` (the cumulative weights), the
    ``interval`` ``[D]`` of each draw; with ``stride`` > 0, interval i starts at position
    ``i * stride``, which rounding cannot take a point before."""
    start, end = starts.index_select(0, interval), ends.index_select(0, interval)
    position = torch.searchsorted(cumulative, torch.minimum(start + share * (end - start), end))
    return torch.maximum(position, interval * stride) if stride else position
