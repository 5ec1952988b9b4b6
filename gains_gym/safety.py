"""Safety limits on the gain vectors sent to a robot, enforced in one place.

Every gain vector that leaves for a robot (the external problem's episodes, the ramps
toward them and the safe starting gains) passes :meth:`SafetyGuard.check` first, whatever a
tuner or plug-in asked:

* **hard limits** -- each gain within ``[hard_lower, hard_upper]`` of the space file
  (default: the space's bounds); the vector must also have one finite number per gain;
* **largest change** -- each gain within ``max_change`` of its value in the last vector
  sent (the first vector sent by a process is the safe starting one, which the external
  problem sends before anything else). The safe starting gains themselves are checked
  against the hard limits only (``check(..., change=False)``): sending them is the stop.

A violation raises :class:`~gains_core.errors.UnsafeGains` and nothing is sent. The
experiment records the iteration as refused (see :mod:`gains_gym.experiment`).
:meth:`SafetyGuard.ramp` gives the intermediate vectors that reach a target within the
largest change, for problems that ramp instead of refusing.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from gains_core.errors import InvalidConfiguration, UnsafeGains
from gains_core.space_file import GainLimits

__all__ = ["SafetyGuard"]


class SafetyGuard:
    """The hard limits and the largest change of a robot's gains.

    Args:
        limits: one :class:`~gains_core.space_file.GainLimits` per gain, in order.
    """

    def __init__(self, limits: Sequence[GainLimits]):
        if not limits:
            raise InvalidConfiguration("SafetyGuard needs the limits of at least one gain.")
        self.limits = tuple(limits)
        self.names = tuple(lim.name for lim in self.limits)
        self.hard_lower = np.array([lim.hard_lower for lim in self.limits], dtype=float)
        self.hard_upper = np.array([lim.hard_upper for lim in self.limits], dtype=float)
        self.max_change = np.array([lim.max_change for lim in self.limits], dtype=float)
        self.safe = np.array([lim.start for lim in self.limits], dtype=float)
        self.last_sent: np.ndarray | None = None
        self.check(self.safe)  # the file's start lies within its own limits

    def check(self, gains: Sequence[float] | np.ndarray, *, change: bool = True) -> np.ndarray:
        """The vector as floats ``(v,)`` if it may be sent now (``change=False``: its hard
        limits only, not its change from the last vector sent).

        Raises:
            UnsafeGains: wrong shape, not finite, beyond a hard limit, or a change from the
                last sent vector larger than ``max_change``; the message names the gains.
        """
        try:
            x = np.asarray(gains, dtype=float)
        except (TypeError, ValueError) as exc:
            raise UnsafeGains(f"Refused to send {gains!r}: not {len(self.names)} numbers.") from exc
        if x.shape != (len(self.names),) or not np.all(np.isfinite(x)):
            raise UnsafeGains(
                f"Refused to send {np.asarray(gains).tolist()}: the robot takes "
                f"{len(self.names)} finite gains ({', '.join(self.names)})."
            )
        bad = [
            f"{n} = {v:g} outside the hard limits [{lo:g}, {hi:g}]"
            for n, v, lo, hi in zip(self.names, x, self.hard_lower, self.hard_upper, strict=True)
            if not lo <= v <= hi
        ]
        if bad:
            raise UnsafeGains(f"Refused to send the gains: {'; '.join(bad)}. Nothing was sent.")
        if change and self.last_sent is not None:
            change_ = np.abs(x - self.last_sent)
            over = [
                f"{n} {p:g} -> {v:g} (change {c:g} > max_change {m:g})"
                for n, p, v, c, m in zip(
                    self.names, self.last_sent, x, change_, self.max_change, strict=True
                )
                if c > m * (1 + 1e-12)
            ]
            if over:
                raise UnsafeGains(
                    f"Refused to send the gains: {'; '.join(over)}. Nothing was sent."
                )
        return x

    def sent(self, gains: np.ndarray) -> None:
        """Remember ``gains`` as the last vector sent."""
        self.last_sent = np.array(gains, dtype=float)

    def ramp(self, target: Sequence[float] | np.ndarray) -> list[np.ndarray]:
        """Intermediate vectors from the last sent one to ``target`` (excluded), evenly
        spaced so that no gain changes more than its ``max_change`` from one to the next;
        empty when ``target`` is within reach (or nothing was sent yet)."""
        x = np.asarray(target, dtype=float)
        if self.last_sent is None or x.shape != self.last_sent.shape:
            return []
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.abs(x - self.last_sent) / self.max_change
        ratio = np.nan_to_num(ratio, nan=0.0, posinf=0.0)
        steps = int(math.ceil(float(np.max(ratio)) - 1e-12)) if ratio.size else 0
        if steps <= 1 or not np.all(np.isfinite(x)):
            return []
        start = self.last_sent
        return [start + (x - start) * (k / steps) for k in range(1, steps)]
