"""Which episode an env plays next: random draws (training) or the file's order, cycling (evaluation).

The one place episodes are chosen: the batched envs (``tasks.lifecycle.NavBatchEnv``) and a ``PointNavEnv``
reset without an ``episode_index`` both draw from an ``EpisodeOrder``.
"""

from __future__ import annotations

import numpy as np


def default_shuffle(split: str, shuffle: bool | None = None) -> bool:
    """``shuffle`` when given, else random order on the train split and the file's order on the others."""
    return split == "train" if shuffle is None else bool(shuffle)


class EpisodeOrder:
    """``next(n)``: the next ``n`` episode indices out of ``count``; ``restart(seed)`` starts the order again.

    Drawing ``n`` at once gives the same indices as ``n`` draws of one (numpy's generator stream).
    """

    def __init__(self, count: int, shuffle: bool = True, seed: int = 0) -> None:
        self.count, self.shuffle = int(count), bool(shuffle)
        self.restart(seed)

    def restart(self, seed: int, start: int = 0) -> None:
        """Start again from the seed; in file order at episode ``start`` (an evaluation resumed there)."""
        self._rng = np.random.default_rng(int(seed))
        self._cursor = int(start)

    def next(self, n: int) -> list[int]:
        if self.shuffle:
            return self._rng.integers(0, self.count, size=n).tolist()
        out = [(self._cursor + k) % self.count for k in range(n)]
        self._cursor += n
        return out
