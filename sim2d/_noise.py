"""Gaussian noise for the per-tick sensor code, drawn in blocks from the run's seeded generator.

``random.Random.gauss`` is a Python function: ~1 us a call on this project's machine, three
calls every 1 kHz firmware tick. :func:`normal_draws` returns the very values successive
``rng.gauss()`` calls would (CPython's Box-Muller pair: ``cos`` then ``sin`` of ``2 pi
u1`` times ``sqrt(-2 ln(1 - u2))``, the half left in ``rng.gauss_next`` first), made a block
at a time, and served by ``next()`` on a C iterator (~40 ns). So a seed gives the same noise
samples as before, draw for draw, as long as every consumer of the generator takes its normal
draws from the one stream, in the same order, and nobody else draws from the generator after
the first block (the stream has drawn ahead).

``gauss(mu, sigma)`` returns ``mu + z * sigma``; with ``mu = 0`` that is ``z * sigma`` (the
sign of an exact zero aside).
"""

from __future__ import annotations

import itertools
import math
import random
from collections.abc import Iterator

__all__ = ["normal_draws"]


def _blocks(rng: random.Random, pairs: int) -> Iterator[list[float]]:
    """Lists of ``2 pairs`` standard normal deviates in ``rng.gauss``' order (the first one
    also takes the pending ``gauss_next``)."""
    log, sqrt, cos, sin, tau = math.log, math.sqrt, math.cos, math.sin, math.tau
    uniform = rng.random
    while True:
        out: list[float] = []
        if rng.gauss_next is not None:  # the other half of a pair a direct gauss() call drew
            out.append(rng.gauss_next)
            rng.gauss_next = None
        for _ in range(pairs):
            x2pi = uniform() * tau
            g2rad = sqrt(-2.0 * log(1.0 - uniform()))
            out.append(cos(x2pi) * g2rad)
            out.append(sin(x2pi) * g2rad)
        yield out


def normal_draws(rng: random.Random, *, block: int = 256) -> Iterator[float]:
    """Endless standard normal deviates, equal to successive ``rng.gauss()`` results, drawn
    ``2 block`` at a time on first need. ``next(stream) * sigma`` for a sample of std sigma."""
    if block < 1:
        raise ValueError(f"block must be at least one pair, got {block!r}")
    return itertools.chain.from_iterable(_blocks(rng, block))
