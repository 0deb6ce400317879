"""Paired comparisons of two controllers on the same episodes: the exact McNemar test of their successes; and
the Wilson score interval of one success rate.

On paired episodes only the discordant ones say which controller is better: b episodes that the first meets
and the second misses, c the other way. Under the null hypothesis (equal success probabilities) each
discordant episode goes either way with probability 1/2, so b ~ Binomial(b + c, 1/2); the exact two-sided
p-value is min(1, 2 P(X <= min(b, c))).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


def exact_mcnemar(b: int, c: int) -> float:
    """The exact two-sided McNemar p-value of `b` and `c` discordant pairs (1.0 when there are none).

    Raises:
        ValueError: a negative count.
    """
    if b < 0 or c < 0:
        raise ValueError(f"discordant counts must be >= 0, got {b} and {c}")
    n = b + c
    if n == 0:
        return 1.0
    k = min(b, c)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def paired_successes(first: Sequence[bool], second: Sequence[bool]) -> dict[str, Any]:
    """The paired comparison of two controllers' successes on the same episodes (in the same order): the
    episodes only the first meets (`only_first`), only the second (`only_second`), the success rates, their
    difference [share of episodes] and the exact McNemar p-value.

    Raises:
        ValueError: sequences of different lengths, or empty.
    """
    if len(first) != len(second) or not first:
        raise ValueError(
            f"paired successes need two equally long, non-empty sequences, got {len(first)}, {len(second)}"
        )
    b = sum(1 for x, y in zip(first, second) if x and not y)
    c = sum(1 for x, y in zip(first, second) if y and not x)
    n = len(first)
    return {
        "episodes": n,
        "only_first": b,
        "only_second": c,
        "success_first": sum(map(bool, first)) / n,
        "success_second": sum(map(bool, second)) / n,
        "difference": (b - c) / n,
        "mcnemar_p": exact_mcnemar(b, c),
    }


def wilson_interval(successes: int, episodes: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate of `successes` out of `episodes` [shares of episodes, in
    [0, 1]]: unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or all successes.

    Raises:
        ValueError: `episodes` below 1, `successes` outside [0, episodes], or `confidence` outside (0, 1).
    """
    if episodes < 1 or not 0 <= successes <= episodes:
        raise ValueError(f"a Wilson interval needs 0 <= successes <= episodes >= 1, got {successes} of {episodes}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    from statistics import NormalDist

    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    n, p = episodes, successes / episodes
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == episodes else min(1.0, centre + half)
    return low, high
