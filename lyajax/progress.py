"""A tqdm progress bar updated between compiled chunks.

It shows env steps per seed (all seeds advance together under ``vmap``), the rate in
env steps per second per seed, the total seed-steps per second, and the latest
evaluation cost averaged over seeds. Nothing here runs inside ``jit``.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from tqdm import tqdm


class Progress:
    """Progress over a run of ``total`` env steps per seed.

    Args:
        total: env steps per seed of the whole run.
        num_seeds: seeds trained together (for the seed-steps/s figure).
        initial: steps already done (a resumed run).
        enabled: false for no output at all (``--no-progress``).
        desc: label at the left of the bar (e.g. ``"lac cartpole-cost"``).
    """

    def __init__(
        self, total: int, num_seeds: int, initial: int = 0, enabled: bool = True, desc: str = ""
    ):
        self.num_seeds = num_seeds
        self._bar = tqdm(
            total=total,
            initial=initial,
            unit="step",
            unit_scale=True,
            desc=desc,
            disable=not enabled,
            file=sys.stderr,
            dynamic_ncols=True,
        )
        self._t0 = time.perf_counter()
        self._steps0 = initial

    def update(self, env_steps: int, metrics: dict[str, np.ndarray]) -> None:
        """Advance to ``env_steps`` (per seed) and show the latest eval metrics.

        Args:
            env_steps: env steps per seed done so far.
            metrics: host arrays ``[num_seeds, C]`` of the chunk just finished.
        """
        postfix = {}
        for name in ("eval/cost", "eval/return", "eval/safety_cost"):
            if name in metrics:
                postfix[name.split("/")[1]] = f"{float(np.nanmean(metrics[name][:, -1])):.4g}"
                break
        elapsed = time.perf_counter() - self._t0
        if elapsed > 0:
            rate = (env_steps - self._steps0) * self.num_seeds / elapsed
            postfix["seed-steps/s"] = f"{rate:.3g}"
        self._bar.set_postfix(postfix, refresh=False)
        self._bar.update(env_steps - self._bar.n)

    def write(self, text: str) -> None:
        """Print a line without breaking the bar."""
        if self._bar.disable:
            print(text, file=sys.stderr)
        else:
            self._bar.write(text, file=sys.stderr)

    def close(self) -> None:
        """Finish the bar."""
        self._bar.close()
