"""Cassie's gait library: optimized walking gaits on a velocity grid, interpolated bilinearly.

The library holds, for each grid velocity ``(vx, vy)``, one left-stance step designed by
:mod:`robots.cassie.gait_optimizer`: the Bézier coefficients of the nine outputs, the
nominal torques and stance-foot forces at the collocation nodes, the nominal pelvis
velocity, and the initial state. A right-stance step at ``(vx, vy)`` is the mirror of the
left-stance gait at ``(vx, -vy)``.

Regenerate the package data file (the paper's grid, 171 gaits) with::

    nice python -m robots.cassie.gait_library generate

which solves the ``vy = 0`` row outward from standing still, then each ``+-vy`` pair
outward from its inner neighbour (warm starts), checkpointing every solved problem to
``--checkpoint`` so that an interrupted run resumes. ``--vx-step``/``--vy-step`` give a
coarser sub-grid with the same command. With the default options (the soft landing of
:class:`~robots.cassie.gait_optimizer.GaitOptions`) the full grid took 6 minutes on one
core of an AMD EPYC (359 s; all 171 gaits converged, the widest backward side steps taking
up to 30 s each, each ``vy = 0`` gait about 1 s once warm-started); the earlier
hard-landing grid took about 45 minutes on a slower machine.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.special import comb

from gains_core.errors import InvalidConfiguration
from robots.control.bezier import bezier_derivative_coefficients

__all__ = ["Gait", "GaitLibrary", "LIBRARY_PATH", "PAPER_VX", "PAPER_VY", "generate", "clamp"]

LIBRARY_PATH = Path(__file__).with_name("gait_library.npz")
PAPER_VX = np.round(np.arange(-0.6, 1.2 + 1e-9, 0.1), 2) + 0.0
PAPER_VY = np.round(np.arange(-0.4, 0.4 + 1e-9, 0.1), 2) + 0.0


def clamp(x: float, lo: float, hi: float) -> float:
    """``x`` limited to ``[lo, hi]`` (a scalar; much faster than ``np.clip`` per tick)."""
    return float(min(max(x, lo), hi))


@dataclass(frozen=True)
class Gait:
    """One (interpolated) left-stance gait.

    Attributes:
        velocity: ``(vx, vy)`` it was made for [m/s].
        step_time: ``T`` [s].
        alpha: Bézier coefficients of the nine outputs ``(9, M + 1)``.
        u: nominal motor torques at the nodes ``(N + 1, 10)`` [N m] (stance leg first).
        f: nominal stance-foot forces ``(N + 1, 5)`` [N] (toe x, y, z; heel y, z).
        pelvis_velocity: nominal pelvis ``(vx, vy)`` at the nodes ``(N + 1, 2)`` [m/s].
        q0, v0: rigid initial state ``(16,)`` each.
    """

    velocity: tuple[float, float]
    step_time: float
    alpha: np.ndarray
    u: np.ndarray
    f: np.ndarray
    pelvis_velocity: np.ndarray
    q0: np.ndarray
    v0: np.ndarray

    def __post_init__(self) -> None:
        # Bézier coefficients of the phase derivatives and the binomials, computed once
        a0 = np.asarray(self.alpha, dtype=float)
        a1 = bezier_derivative_coefficients(a0)
        a2 = bezier_derivative_coefficients(a1)
        object.__setattr__(self, "_coeffs", (a0, a1, a2))
        object.__setattr__(
            self, "_binom", tuple(comb(a.shape[1] - 1, np.arange(a.shape[1])) for a in (a0, a1, a2))
        )

    def desired(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``y_d, ydot_d, yddot_d`` (9,) each at phase ``tau`` in [0, 1] (time rates)."""
        s = clamp(tau, 0.0, 1.0)
        out = []
        for a, b in zip(self._coeffs, self._binom, strict=True):
            k = np.arange(a.shape[1])
            out.append(a @ (b * s**k * (1.0 - s) ** (k[::-1])))
        T = self.step_time
        return out[0], out[1] / T, out[2] / T**2

    def at_nodes(self, arr: np.ndarray, tau: float) -> np.ndarray:
        """Linear interpolation of a node series ``(N + 1, k)`` at phase ``tau``."""
        n = arr.shape[0] - 1
        s = clamp(tau, 0.0, 1.0) * n
        i = min(int(s), n - 1)
        w = s - i
        return (1 - w) * arr[i] + w * arr[i + 1]


class GaitLibrary:
    """Gaits on a rectilinear ``(vx, vy)`` grid with bilinear interpolation.

    Args:
        data: arrays as saved by :meth:`save` (``vx``, ``vy``, ``alpha``, ``u``, ``f``,
            ``pelvis_velocity``, ``q0``, ``v0``, ``step_time``, ``success``).
    """

    FIELDS = ("alpha", "u", "f", "pelvis_velocity", "q0", "v0")

    def __init__(self, data: dict[str, np.ndarray]):
        missing = [k for k in ("vx", "vy", "step_time", *self.FIELDS) if k not in data]
        if missing:
            raise InvalidConfiguration(f"Gait library data lacks {missing}.")
        self.vx = np.asarray(data["vx"], dtype=float)
        self.vy = np.asarray(data["vy"], dtype=float)
        self.step_time = float(data["step_time"])
        self.arrays = {k: np.asarray(data[k], dtype=float) for k in self.FIELDS}
        self.success = np.asarray(data.get("success", np.ones((len(self.vx), len(self.vy)))))
        for k, a in self.arrays.items():
            if a.shape[:2] != (len(self.vx), len(self.vy)):
                raise InvalidConfiguration(f"Gait library field {k} has shape {a.shape}.")

    @classmethod
    def load(cls, path: str | Path = LIBRARY_PATH) -> GaitLibrary:
        path = Path(path)
        if not path.exists():
            raise InvalidConfiguration(
                f"No gait library at {path}; generate it with "
                "`nice python -m robots.cassie.gait_library generate`."
            )
        with np.load(path) as z:
            return cls({k: z[k] for k in z.files})

    def save(self, path: str | Path = LIBRARY_PATH) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(
            path,
            vx=self.vx,
            vy=self.vy,
            step_time=self.step_time,
            success=self.success,
            **self.arrays,
        )
        return path

    @property
    def size(self) -> int:
        return len(self.vx) * len(self.vy)

    def gait(self, vx: float, vy: float) -> Gait:
        """The bilinear interpolation of the four grid gaits around ``(vx, vy)`` (clipped)."""
        x = float(np.clip(vx, self.vx[0], self.vx[-1]))
        y = float(np.clip(vy, self.vy[0], self.vy[-1]))
        i, wx = _bracket(self.vx, x)
        j, wy = _bracket(self.vy, y)
        i1, j1 = min(i + 1, len(self.vx) - 1), min(j + 1, len(self.vy) - 1)
        out = {}
        for k, a in self.arrays.items():
            out[k] = (
                (1 - wx) * (1 - wy) * a[i, j]
                + wx * (1 - wy) * a[i1, j]
                + (1 - wx) * wy * a[i, j1]
                + wx * wy * a[i1, j1]
            )
        return Gait(velocity=(x, y), step_time=self.step_time, **out)


def _bracket(grid: np.ndarray, x: float) -> tuple[int, float]:
    if len(grid) == 1:
        return 0, 0.0
    i = int(np.clip(np.searchsorted(grid, x, side="right") - 1, 0, len(grid) - 2))
    w = (x - grid[i]) / (grid[i + 1] - grid[i])
    return i, float(np.clip(w, 0.0, 1.0))


# ---------------------------------------------------------------------- generation
def _order(vx: np.ndarray) -> list[int]:
    """Indices of ``vx`` from the one nearest 0 outward, alternating sides."""
    return sorted(range(len(vx)), key=lambda i: (abs(vx[i]), vx[i] < 0))


def generate(
    vx: np.ndarray = PAPER_VX,
    vy: np.ndarray = PAPER_VY,
    checkpoint: str | Path = "gait_checkpoints",
    out: str | Path = LIBRARY_PATH,
    log=print,
    options=None,
) -> GaitLibrary:
    """Optimize every gait of the grid (warm-started from neighbours) and save the library.

    ``vy`` must be symmetric about 0 (each ``+-vy`` pair is one periodic problem);
    ``options`` are the optimizer's (:class:`robots.cassie.gait_optimizer.GaitOptions`,
    default its defaults).
    """
    from robots.cassie.gait_optimizer import GaitOptimizer

    vx = np.round(np.asarray(vx, dtype=float), 4) + 0.0  # + 0.0: no negative zeros
    vy = np.round(np.asarray(vy, dtype=float), 4) + 0.0
    if not np.allclose(np.sort(vy), np.sort(-vy)):
        raise InvalidConfiguration(f"vy grid must be symmetric about 0, got {vy}.")
    ck = Path(checkpoint)
    ck.mkdir(parents=True, exist_ok=True)
    opt = GaitOptimizer(options) if options is not None else GaitOptimizer()
    # warm starts that do not converge in 600 iterations rarely do later
    warm = GaitOptimizer(replace(opt.opt, max_iter=600), model=opt.model)
    # every solved step on disk (this grid or another) can warm-start a neighbour
    steps, ok = load_checkpoints(ck)

    def key_path(a, b):
        return ck / f"gait_vx{a:+.2f}_vy{b:+.2f}.pkl"

    def nearest(key, along_vy: bool):
        """The closest converged step toward ``key``: smaller |vy| at the same vx, or the
        nearest vx at the same vy."""
        a, b = key
        if along_vy:
            cands = [
                k
                for k in steps
                if ok[k] and k[0] == a and abs(k[1]) < abs(b) - 1e-9 and k[1] * b >= 0
            ]
            return max(cands, key=lambda k: abs(k[1]), default=None)
        cands = [k for k in steps if ok[k] and abs(k[1] - b) < 1e-9 and k[0] != a]
        return min(cands, key=lambda k: abs(k[0] - a), default=None)

    def attempt(keys, near) -> object:
        r = warm.solve(keys, guesses=[opt.guess_from(steps[n]) for n in near])
        log(f"  {keys} from {near}: {r.status} iters {r.iterations}")
        return r

    def solve(keys, depth: int = 0) -> bool:
        """Solve ``keys`` (one step, or a +-vy pair); True when it converged."""
        keys = [(float(a) + 0.0, float(b) + 0.0) for a, b in keys]
        if all(k in steps and ok[k] for k in keys):
            return True
        t0 = time.perf_counter()
        res = None
        # 1. the nearest converged gait at another vx, same vy; 2. smaller |vy|, same vx
        for along in (False, True):
            near = [nearest(k, along) for k in keys]
            if any(n is None for n in near):
                continue
            r = attempt(keys, near)
            if res is None or r.success or (not res.success and r.cost < res.cost):
                res = r
            if r.success:
                break
        if (res is None or not res.success) and depth < 2:
            # 3. continuation through the midpoint in vy (checkpointed, not in the grid)
            near = [nearest(k, True) for k in keys]
            if all(n is not None for n in near) and abs(keys[0][1] - near[0][1]) > 0.05:
                mid = [
                    (k[0], round(0.5 * (k[1] + n[1]), 4)) for k, n in zip(keys, near, strict=True)
                ]
                if solve(mid, depth + 1):
                    r = attempt(keys, mid)
                    if res is None or r.success or r.cost < res.cost:
                        res = r
        if res is None or (not res.success and len(keys) == 1):
            r = opt.solve(keys)  # 4. from the crude guess
            if res is None or r.success or r.cost < res.cost:
                res = r
        log(
            f"{keys}: {res.status} cost {res.cost:.4f} iters {res.iterations} "
            f"{time.perf_counter() - t0:.1f} s"
        )
        for k, st in zip(keys, res.steps, strict=True):
            steps[k], ok[k] = st, res.success
            with open(key_path(*k), "wb") as fh:
                pickle.dump((st, res.success), fh)
        return res.success

    t_start = time.perf_counter()
    pos_vy = sorted(float(b) for b in vy if b > 0)
    order = _order(vx)
    # the vy = 0 row outward from standing still, then each +-vy pair outward in |vy|
    for i in order:
        solve([(vx[i], 0.0)])
    # side-stepping: forward speeds first (backward side-stepping converges slowest)
    order_pairs = sorted(range(len(vx)), key=lambda i: (vx[i] < 0, abs(vx[i])))
    for b in pos_vy:
        for i in order_pairs:
            solve([(vx[i], b), (vx[i], -b)])
    log(f"generation took {time.perf_counter() - t_start:.0f} s")
    lib = assemble(steps, ok, vx, vy, opt.opt.step_time)
    lib.save(out)
    log(f"saved {lib.size} gaits ({int(lib.success.sum())} converged) to {out}")
    return lib


def load_checkpoints(checkpoint: str | Path) -> tuple[dict, dict]:
    """Solved steps of a checkpoint folder: ``({(vx, vy): StepSolution}, {(vx, vy): ok})``."""
    steps, ok = {}, {}
    for p in sorted(Path(checkpoint).glob("gait_vx*_vy*.pkl")):
        name = p.stem.split("_")
        key = (float(name[1][2:]), float(name[2][2:]))
        with open(p, "rb") as fh:
            steps[key], ok[key] = pickle.load(fh)
    return steps, ok


def assemble(steps: dict, ok: dict, vx, vy, step_time: float) -> GaitLibrary:
    """A library from solved steps keyed by ``(vx, vy)`` (every grid point present)."""
    data = {"vx": np.asarray(vx, float), "vy": np.asarray(vy, float), "step_time": step_time}
    shape = (len(vx), len(vy))
    fields = {k: [] for k in GaitLibrary.FIELDS}
    success = np.zeros(shape, dtype=bool)
    from robots.cassie.gait_optimizer import fit_outputs

    for i, a in enumerate(vx):
        for j, b in enumerate(vy):
            s = steps[(float(a), float(b))]
            fit_outputs(s)
            success[i, j] = ok[(float(a), float(b))]
            fields["alpha"].append(s.alpha)
            fields["u"].append(s.u)
            fields["f"].append(s.f)
            fields["pelvis_velocity"].append(s.v[:, :2])
            fields["q0"].append(s.q[0])
            fields["v0"].append(s.v[0])
    for k, lst in fields.items():
        arr = np.array(lst)
        data[k] = arr.reshape(shape + arr.shape[1:])
    data["success"] = success
    return GaitLibrary(data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m robots.cassie.gait_library")
    sub = parser.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="optimize the gait grid and save the library")
    g.add_argument("--vx-min", type=float, default=-0.6)
    g.add_argument("--vx-max", type=float, default=1.2)
    g.add_argument("--vx-step", type=float, default=0.1)
    g.add_argument("--vy-max", type=float, default=0.4)
    g.add_argument("--vy-step", type=float, default=0.1)
    g.add_argument("--checkpoint", default="gait_checkpoints")
    g.add_argument("--out", default=str(LIBRARY_PATH))
    g.add_argument(
        "--landing-speed", type=float, default=None,
        help="largest downward speed of the swing foot at touchdown [m/s]",
    )  # fmt: skip
    g.add_argument("--landing-fraction", type=float, default=None)
    g.add_argument("--clearance", type=float, default=None, help="mid-step clearance [m]")
    g.add_argument("--clearance-profile", choices=("sine", "sine2"), default=None)
    args = parser.parse_args(argv)
    vx = np.round(np.arange(args.vx_min, args.vx_max + 1e-9, args.vx_step), 4) + 0.0
    vyp = np.round(np.arange(0.0, args.vy_max + 1e-9, args.vy_step), 4) + 0.0
    vy = np.concatenate([-vyp[:0:-1], vyp])
    from robots.cassie.gait_optimizer import GaitOptions

    given = {
        k: getattr(args, k)
        for k in ("landing_speed", "landing_fraction", "clearance_profile", "clearance")
        if getattr(args, k) is not None
    }
    options = GaitOptions(**given) if given else None
    generate(
        vx, vy, checkpoint=args.checkpoint, out=args.out, options=options,
        log=lambda s: print(s, flush=True),
    )  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
