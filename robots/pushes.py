"""External pushes on a walking robot, as in the paper's robustness evaluation.

A :class:`Push` is a constant force on one body for a short time (a shove with a hand or a
stick: about 0.1 s); its impulse ``force * duration`` [N s] is what a person controls. A
:class:`PushSchedule` holds the pushes of one episode and writes them into MuJoCo's
``xfrc_applied`` tick by tick. :meth:`PushSchedule.random` draws a seeded schedule
(times, directions, impulses) from a :class:`PushPlan`, the user-facing description that
an environment takes as an option.

:func:`push_outcomes` reads what each push did from an episode's fall time: a push is
survived when the robot did not fall within ``recovery_time`` after it ends.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import mujoco
import numpy as np

from gains_core import values
from gains_core.errors import InvalidConfiguration, UnknownName

__all__ = ["Push", "PushSchedule", "PushPlan", "push_outcomes", "as_push_plan"]


@dataclass(frozen=True)
class Push:
    """One push.

    Attributes:
        time: start [s].
        force: force in the world frame ``(fx, fy, fz)`` [N].
        duration: how long it lasts [s].
        body: the MuJoCo body pushed.
    """

    time: float
    force: tuple[float, float, float]
    duration: float = 0.1
    body: str = "pelvis"

    def __post_init__(self) -> None:
        f = np.asarray(self.force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise InvalidConfiguration(f"A push force is (fx, fy, fz) in N, got {self.force!r}.")
        if not (np.isfinite(self.time) and self.time >= 0):
            raise InvalidConfiguration(f"A push starts at a time >= 0 s, got {self.time}.")
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise InvalidConfiguration(f"A push lasts a positive time [s], got {self.duration}.")
        object.__setattr__(self, "force", tuple(float(x) for x in f))

    @property
    def impulse(self) -> float:
        """``|force| * duration`` [N s]."""
        return float(np.linalg.norm(self.force) * self.duration)

    @property
    def end(self) -> float:
        """When the push stops [s]."""
        return self.time + self.duration


@dataclass(frozen=True)
class PushPlan:
    """How an episode's pushes are drawn (an environment option).

    Attributes:
        count: pushes per episode.
        impulse: impulse of each push [N s]: one value, or ``(low, high)`` to draw from.
        duration: duration of each push [s].
        window: ``(first, last)`` start times the pushes are drawn in [s]; pushes are at
            least ``spacing`` apart.
        spacing: least time between the starts of two pushes [s].
        directions: which ways a push may go, as angles from the robot's forward ``+x``
            about the vertical [deg] (0 forward, 180 backward, 90 to the left); one is
            drawn per push. Sagittal pushes: ``(0, 180)``.
        body: the body pushed.
    """

    count: int = 1
    impulse: float | tuple[float, float] = 10.0
    duration: float = 0.1
    window: tuple[float, float] = (2.0, 6.0)
    spacing: float = 2.0
    directions: tuple[float, ...] = (0.0, 180.0)
    body: str = "pelvis"

    def __post_init__(self) -> None:
        if int(self.count) != self.count or self.count < 0:
            raise InvalidConfiguration(f"count must be a non-negative integer, got {self.count}.")
        imp = np.atleast_1d(np.asarray(self.impulse, dtype=float))
        if imp.size not in (1, 2) or not np.all(np.isfinite(imp)) or np.any(imp < 0):
            raise InvalidConfiguration(
                f"impulse must be a non-negative number or (low, high) [N s], got {self.impulse!r}."
            )
        if imp.size == 2 and imp[0] > imp[1]:
            raise InvalidConfiguration(f"impulse (low, high) needs low <= high: {self.impulse!r}.")
        w = np.asarray(self.window, dtype=float)
        if w.shape != (2,) or not np.all(np.isfinite(w)) or w[0] < 0 or w[0] > w[1]:
            raise InvalidConfiguration(f"window must be (first, last) >= 0 s, got {self.window!r}.")
        if not (self.duration > 0 and self.spacing >= self.duration):
            raise InvalidConfiguration("duration must be positive and spacing >= duration [s].")
        if len(self.directions) == 0 or not np.all(np.isfinite(self.directions)):
            raise InvalidConfiguration("directions must be one or more finite angles [deg].")
        if self.count > 1 and (w[1] - w[0]) < (self.count - 1) * self.spacing:
            raise InvalidConfiguration(
                f"{self.count} pushes {self.spacing} s apart do not fit in the window "
                f"{self.window!r}: widen it or lower count/spacing."
            )


@dataclass(frozen=True)
class PushSchedule:
    """The pushes of one episode, in time order.

    Attributes:
        pushes: the pushes.
    """

    pushes: tuple[Push, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pushes", tuple(sorted(self.pushes, key=lambda p: p.time)))

    @classmethod
    def random(cls, plan: PushPlan, rng: np.random.Generator) -> PushSchedule:
        """Draw a schedule from ``plan`` with ``rng`` (same generator state, same pushes)."""
        if plan.count == 0:
            return cls(())
        lo, hi = plan.window
        free = (hi - lo) - (plan.count - 1) * plan.spacing
        # sorted uniform offsets in the free time, then the spacing added back
        starts = np.sort(rng.uniform(0.0, free, plan.count)) + lo
        starts += np.arange(plan.count) * plan.spacing
        imp = np.atleast_1d(np.asarray(plan.impulse, dtype=float))
        impulses = (
            rng.uniform(imp[0], imp[-1], plan.count)
            if imp.size == 2
            else np.full(plan.count, imp[0])
        )
        angles = np.deg2rad(np.asarray(plan.directions, dtype=float))
        heading = angles[rng.integers(0, angles.size, plan.count)]
        pushes = []
        for t, j, a in zip(starts, impulses, heading, strict=True):
            f = j / plan.duration
            pushes.append(
                Push(float(t), (f * np.cos(a), f * np.sin(a), 0.0), plan.duration, plan.body)
            )
        return cls(tuple(pushes))

    def applier(self, model: mujoco.MjModel):
        """A function ``apply(data, t)`` that sets ``data.xfrc_applied`` for time ``t`` [s].

        Raises:
            UnknownName: a push names a body the model does not have.
        """
        bodies = [model.body(i).name for i in range(model.nbody)]
        ids = []
        for p in self.pushes:
            if p.body not in bodies:
                raise UnknownName("body to push", p.body, bodies)
            ids.append(bodies.index(p.body))
        spans = [
            (p.time, p.end, i, np.asarray(p.force)) for p, i in zip(self.pushes, ids, strict=True)
        ]
        active: list[int] = []

        def apply(data: mujoco.MjData, t: float) -> None:
            for i in active:
                data.xfrc_applied[i, :3] = 0.0
            active.clear()
            for start, end, body, force in spans:
                if start <= t < end:
                    data.xfrc_applied[body, :3] += force
                    active.append(body)

        return apply

    def as_dict(self) -> list[dict[str, Any]]:
        """The pushes as plain dicts (for ``Trajectory.extra`` and JSON)."""
        return [
            {"time": p.time, "force": list(p.force), "duration": p.duration, "body": p.body}
            for p in self.pushes
        ]


def push_outcomes(
    pushes: Sequence[Mapping[str, Any]],
    *,
    end_time: float,
    fell: bool,
    recovery_time: float = 2.0,
) -> dict[str, float]:
    """What the pushes of an episode did.

    Args:
        pushes: the pushes (:meth:`PushSchedule.as_dict`).
        end_time: when the episode ended [s] (at the fall, if it fell).
        fell: whether it ended with a fall.
        recovery_time: a push is survived when no fall follows within this time after its
            end [s]; a push whose window the episode did not reach (no fall) is not counted.

    Returns:
        ``pushes`` (pushes that began before the end), ``pushes_survived``,
        ``push_survival`` (survived / counted; 1 when none counted), ``fell_after_push``
        (1 if the fall came within ``recovery_time`` of a push's end).
    """
    begun = [p for p in pushes if p["time"] < end_time]
    survived = counted = 0
    fell_after = False
    for p in begun:
        end = p["time"] + p["duration"]
        if fell and end_time <= end + recovery_time:
            counted += 1
            fell_after = True
        elif end + recovery_time <= end_time:
            counted += 1
            survived += 1
    return {
        "pushes": float(len(begun)),
        "pushes_survived": float(survived),
        "push_survival": float(survived / counted) if counted else 1.0,
        "fell_after_push": float(fell_after),
    }


def as_push_plan(value: Any, *, body: str, directions: tuple[float, ...]) -> PushPlan | None:
    """An environment's ``pushes`` option -> :class:`PushPlan` (or ``None``: no pushes).

    Accepts ``None``, a :class:`PushPlan`, or a mapping of its fields; ``body`` and
    ``directions`` are the robot's defaults when the mapping does not set them.
    """
    if value is None or value is False:
        return None
    if isinstance(value, PushPlan):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in fields(PushPlan)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise UnknownName("push option", unknown[0], known)
        given = values.fields_of("pushes", PushPlan, value)
        opts = {"body": body, "directions": directions, **given}
        for key in ("window", "directions"):
            if key in opts:
                row = values.reals(f"pushes option {key!r}", opts[key]).reshape(-1)
                opts[key] = tuple(row.tolist())
        if "impulse" in opts:
            impulse = values.reals("pushes option 'impulse'", opts["impulse"])
            opts["impulse"] = float(impulse) if impulse.ndim == 0 else tuple(impulse.tolist())
        return PushPlan(**opts)
    raise InvalidConfiguration(
        f"pushes must be None, a PushPlan or a mapping of its fields; got {value!r}."
    )
