"""What the env faces do when ``step`` is called outside an episode (shared wording).

Before the first ``reset``: ``gymnasium.error.ResetNeeded``, as Gymnasium's and PettingZoo's
order-enforcing wrappers raise. After the episode ended: nothing is simulated; one warning per
episode (PettingZoo's wording) and a documented value (five empty dicts for the PettingZoo
parallel env, the last step's result with zero reward for the Gymnasium face).
"""

from __future__ import annotations

import warnings


def warn_step_after_end(why: str, returns: str) -> None:
    """The once-per-episode warning of a ``step`` after the end."""
    warnings.warn(
        f"step() called after the episode ended ({why}); nothing was simulated and it returns "
        f"{returns}. Should reset() first.",
        UserWarning,
        stacklevel=3,
    )
