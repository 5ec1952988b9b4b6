"""HZD walking gaits for Cassie by direct collocation (CasADi + IPOPT), rigid model.

One *step* is a left-stance single-support phase of fixed duration ``T`` on ``N``
intervals, ending in a plastic impact of the right (swing) foot; a right-stance step is
the mirror image of a left-stance step (pelvis ``y``, roll and yaw negated, legs
swapped). A gait at lateral speed ``vy`` alternates a left step at ``(vx, vy)`` and a
right step at ``(vx, vy)``, i.e. the mirror of a left step at ``(vx, -vy)``; the two are
optimized together as one periodic two-step problem (one step + mirror when ``vy = 0``).

Per node ``k``: coordinates ``q`` (16), rates ``v`` (16), accelerations ``a`` (16), motor
torques ``u`` (10) and the stance-foot force ``f`` (5: toe ``x, y, z``, heel ``y, z``; the
line foot is held at its two ends, which leaves it free to roll about the line).

Constraints:
    * dynamics ``M a + h = B u + J_st' f`` (inverse dynamics by RNEA, ``rigid_model``);
    * stance foot fixed: ``J_st a + Jdot_st v = 0`` at every node, the stance toe at the
      origin at the first node (its height, level and velocity follow from periodicity);
    * integration ``q+ = q + h v + h^2/6 (2a + a+)``, ``v+ = v + h/2 (a + a+)``;
    * unilateral contact at toe and heel, friction pyramid ``mu = 0.4`` (margin below the
      paper's 0.6), stance toe torque 0 (passive ankle), torque and joint limits;
    * swing-foot clearance ``z >= 0.08 sin(pi tau)``, a stance width of 0.08 m (centre lines);
    * the swing foot lands level at ``tau = 1`` moving down; plastic impact
      ``M (v+ - v-) = J_sw' Lambda``, ``J_sw v+ = 0``, ``Lambda_z >= 0``;
    * periodicity through the mirror map; the pelvis moves ``(vx, vy) T`` per step.

Cost: ``sum h (|u / u_max|^2 + 1e-3 |a|^2 / 100) + 10 |Lambda|^2 / (m g T)^2`` plus small
penalties on pelvis roll, pitch and the hip yaws.

Scaling: IPOPT sees accelerations in units of 10, torques in units of their limits,
forces in units of half the weight, impulses in units of 10 N s, and the inverse-dynamics
and impact rows divided by 100 N (m) and 10 N s (``SCALE_*``). Unscaled, the torques and
forces (hundreds of N (m)) had objective curvature near 1e-6, so any Hessian
regularization froze them: warm starts crawled at ``mu = 1e-11`` for hundreds of
iterations (backward side-stepping never converged in 600), and a gait from the crude
guess took about 800 iterations; scaled, that gait takes about 25 and the side-stepping
neighbours tens.

The NLP is built once per number of steps with the target velocities as parameters and
reused for every gait.

After the solve, the nine outputs (``outputs.py``) at the nodes are fitted with Bézier
polynomials of degree ``M`` over ``tau = t / T``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
from scipy.special import comb

from robots.cassie import constants as C
from robots.cassie.outputs import outputs_left_stance
from robots.cassie.rigid_model import N_RIGID, RigidCassie

__all__ = ["GaitOptions", "StepSolution", "GaitOptimizer", "mirror16", "bernstein"]

#: Scales of the decision variables and constraint rows, so that IPOPT sees numbers of
#: order one: accelerations [rad/s^2 or m/s^2], foot forces [N], impact impulses [N s],
#: and the inverse-dynamics rows [N m or N]; torques are scaled by their limits.
SCALE_A = 10.0
SCALE_F = 0.5 * C.TOTAL_MASS * C.GRAVITY
SCALE_IMPULSE = 10.0
SCALE_TORQUE = 100.0

#: IPOPT statuses taken as a converged gait (see ``GaitOptions.acceptable_tol``).
CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")

STANCE_ROWS = [0, 1, 2, 4, 5]  # left toe xyz, left heel yz in the stacked foot points
SWING_ROWS = [6, 7, 8, 10, 11]  # right toe xyz, right heel yz


def mirror16(x: np.ndarray | ca.MX) -> np.ndarray | ca.MX:
    """Mirror rigid coordinates or rates ``(16,)``: y, yaw, roll negated, legs swapped."""
    sign = [1, -1, 1, -1, 1, -1]
    base = [sign[i] * x[i] for i in range(6)]
    legs = [x[11 + i] for i in range(5)] + [x[6 + i] for i in range(5)]
    if isinstance(x, np.ndarray):
        return np.array(base + legs)
    return ca.vertcat(*base, *legs)


def bernstein(m: int, s: np.ndarray) -> np.ndarray:
    """Bernstein basis ``(n, m + 1)`` at phases ``s`` (n,)."""
    k = np.arange(m + 1)
    s = np.asarray(s, dtype=float)[:, None]
    return comb(m, k) * s**k * (1.0 - s) ** (m - k)


@dataclass(frozen=True)
class GaitOptions:
    """Settings of the gait optimization.

    Attributes:
        step_time: duration of one step ``T`` [s].
        intervals: collocation intervals per step ``N``.
        degree: Bézier degree ``M`` of the fitted outputs.
        friction: friction coefficient used in the design [-].
        clearance: swing-foot clearance at mid-step [m].
        min_width: least lateral distance of the swing foot from the stance foot [m]
            (0.12 made side-stepping beyond 0.15 m/s infeasible: the narrow step needs
            less).
        max_iter: IPOPT iteration limit.
        tol: IPOPT convergence tolerance (scaled KKT error).
        acceptable_tol, acceptable_constr_viol_tol: IPOPT's "acceptable" stop: KKT
            error below ``acceptable_tol`` with the constraints (dynamics, contact,
            impact, periodicity) met to ``acceptable_constr_viol_tol`` for 10 iterations
            in a row. Wide side steps approach their optimum with a KKT error that
            creeps below 1e-4 but not to 1e-6 in hundreds of iterations (the Hessian
            needs a large inertia correction there); such a gait is exactly feasible
            and optimal to 1e-4, and is taken as converged.
        mu_strategy: IPOPT barrier update (``"adaptive"`` or ``"monotone"``).
        landing_speed: the largest downward speed of the swing toe and heel at touchdown
            [m/s] (they must also come down at 0.05 m/s or more), and over the last
            ``landing_fraction`` of the step. The package library's gaits come down at
            0.3 m/s over the last 15 % of the step with the ``sine2`` clearance (a soft
            landing); the earlier library (0.8 m/s at touchdown only, ``sine``) landed at
            1.2 to 1.5 m/s under ``lab``.
        landing_fraction: the final part of the step [-] in which the swing foot comes down
            no faster than ``landing_speed`` (0: at touchdown only).
        clearance_profile: the least swing-foot height along the step,
            ``clearance * sin(pi tau)`` (``"sine"``) or ``clearance * sin(pi tau)**2``
            (``"sine2"``: as high at mid-step, flat at lift-off and touchdown, so that a
            slow final descent is feasible).
    """

    step_time: float = 0.4
    intervals: int = 20
    degree: int = 6
    friction: float = 0.4
    clearance: float = 0.08
    min_width: float = 0.08
    max_iter: int = 1500
    tol: float = 1e-6
    acceptable_tol: float = 1e-4
    acceptable_constr_viol_tol: float = 1e-8
    mu_strategy: str = "adaptive"
    landing_speed: float = 0.3
    landing_fraction: float = 0.15
    clearance_profile: str = "sine2"


@dataclass
class StepSolution:
    """One optimized left-stance step.

    Attributes:
        velocity: target ``(vx, vy)`` [m/s].
        t: node times ``(N + 1,)`` [s].
        q, v, a: ``(N + 1, 16)`` coordinates, rates, accelerations.
        u: ``(N + 1, 10)`` motor torques [N m]; f: ``(N + 1, 5)`` stance-foot forces [N].
        v_post: post-impact rates ``(16,)``; impulse: impact impulse ``(5,)`` [N s].
        outputs: outputs at the nodes ``(N + 1, 9)``; alpha: Bézier ``(9, M + 1)``.
        fit_rms: RMS error of the Bézier fit per output ``(9,)``.
    """

    velocity: tuple[float, float]
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    f: np.ndarray
    v_post: np.ndarray
    impulse: np.ndarray
    outputs: np.ndarray = field(default=None)  # type: ignore[assignment]
    alpha: np.ndarray = field(default=None)  # type: ignore[assignment]
    fit_rms: np.ndarray = field(default=None)  # type: ignore[assignment]


@dataclass
class _Problem:
    """A built NLP: the Opti stack, per step the physical expressions ``(Q, V, A, U, F,
    Vp, Lam)``, the scaled decision variables, the velocity parameters, the cost."""

    opti: ca.Opti
    steps: list[tuple]
    raw: list[tuple]
    params: list
    cost: ca.MX


@dataclass
class GaitResult:
    """Outcome of one periodic gait problem."""

    steps: list[StepSolution]
    success: bool
    status: str
    cost: float
    iterations: int
    solve_time: float


def _limits() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    lo = np.full(N_RIGID, -np.inf)
    hi = np.full(N_RIGID, np.inf)
    lo[2], hi[2] = 0.8, 1.0
    lo[3:6], hi[3:6] = -0.3, 0.3
    for i in range(2):
        for k, j in enumerate(C.MOTOR_JOINTS):
            r = np.deg2rad(C.JOINT_RANGE_DEG[j])
            lo[6 + 5 * i + k], hi[6 + 5 * i + k] = r[0] + 0.02, r[1] - 0.02
        # tarsus = 13 deg - knee within its range
        t = np.deg2rad(C.JOINT_RANGE_DEG["tarsus"])
        kidx = 6 + 5 * i + 3
        lo[kidx] = max(lo[kidx], C.TARSUS_OFFSET - t[1] + 0.02)
        hi[kidx] = min(hi[kidx], C.TARSUS_OFFSET - t[0] - 0.02)
    umax = np.array([C.JOINT_TORQUE_LIMIT[j] for _ in C.LEGS for j in C.MOTOR_JOINTS])
    return lo, hi, umax


class GaitOptimizer:
    """Builds and solves the periodic gait NLP.

    Args:
        options: :class:`GaitOptions`.
        model: the symbolic rigid model (built once, shared across gaits).
    """

    def __init__(self, options: GaitOptions | None = None, model: RigidCassie | None = None):
        self.opt = options or GaitOptions()
        self.model = model or RigidCassie()
        self.fn = self.model.functions()
        self.q_lo, self.q_hi, self.u_max = _limits()
        z = ca.SX.sym("z", 12)
        self.y_fn = ca.Function("y", [z], [outputs_left_stance(z)])
        self._problems: dict[tuple[int, bool], _Problem] = {}

    # ------------------------------------------------------------------ guesses
    def initial_guess(self, velocity: tuple[float, float]) -> dict[str, np.ndarray]:
        """A crude guess: standing pose, pelvis moving at ``velocity``, swing knee bent."""
        o = self.opt
        N, T = o.intervals, o.step_time
        t = np.linspace(0.0, T, N + 1)
        tau = t / T
        q = np.zeros((N + 1, N_RIGID))
        stand = [0.0, 0.0, C.STANDING["hip_pitch"], C.STANDING["knee"], C.STANDING["foot"]]
        q[:, 6:11] = stand
        q[:, 11:16] = stand
        q[:, 0] = velocity[0] * (t - T / 2) - 0.03
        q[:, 1] = -0.135 + velocity[1] * (t - T / 2)
        q[:, 2] = C.STANDING_HEIGHT - 0.02
        bend = np.sin(np.pi * tau) * 0.5
        q[:, 13] += -0.5 * bend
        q[:, 14] += -2 * 0.5 * bend
        q[:, 15] += 0.5 * bend
        v = np.gradient(q, t, axis=0)
        a = np.gradient(v, t, axis=0)
        u = np.zeros((N + 1, 10))
        mg = C.TOTAL_MASS * C.GRAVITY
        f = np.tile([0.0, 0.0, mg / 2, 0.0, mg / 2], (N + 1, 1))
        return {
            "q": q,
            "v": v,
            "a": a,
            "u": u,
            "f": f,
            "v_post": v[0].copy(),
            "impulse": np.zeros(5),
        }

    @staticmethod
    def guess_from(step: StepSolution) -> dict[str, np.ndarray]:
        """A warm start from a solved step (a neighbour of the grid)."""
        return {
            "q": step.q,
            "v": step.v,
            "a": step.a,
            "u": step.u,
            "f": step.f,
            "v_post": step.v_post,
            "impulse": step.impulse,
        }

    # ------------------------------------------------------------------ problem
    def _build(self, n_steps: int, verbose: bool = False) -> _Problem:
        """The periodic NLP of ``n_steps`` left-stance steps, target velocities as
        parameters (built once per ``n_steps`` and reused across gaits)."""
        o = self.opt
        N, T = o.intervals, o.step_time
        h = T / N
        opti = ca.Opti()
        fid, fjac, fjd = self.fn["id"], self.fn["jac_feet"], self.fn["jdot_v"]
        fmass, ffeet = self.fn["mass"], self.fn["feet"]
        B = ca.DM(self.model.B)
        mg = C.TOTAL_MASS * C.GRAVITY
        mu = o.friction
        r = C.FOOT_RADIUS
        su = ca.DM(self.u_max)
        steps, raw, params = [], [], []
        cost = 0
        for _ in range(n_steps):
            # decision variables in scaled units (see SCALE_*), physical expressions below
            Q = opti.variable(N_RIGID, N + 1)
            V = opti.variable(N_RIGID, N + 1)
            As = opti.variable(N_RIGID, N + 1)
            Us = opti.variable(10, N + 1)
            Fs = opti.variable(5, N + 1)
            Vp = opti.variable(N_RIGID)
            Ls = opti.variable(5)
            vel = opti.parameter(2)
            A, U, F, Lam = SCALE_A * As, ca.diag(su) @ Us, SCALE_F * Fs, SCALE_IMPULSE * Ls
            steps.append((Q, V, A, U, F, Vp, Lam))
            raw.append((Q, V, As, Us, Fs, Vp, Ls))
            params.append(vel)
            for k in range(N + 1):
                q, v, a, u, f = Q[:, k], V[:, k], A[:, k], U[:, k], F[:, k]
                J = fjac(q)
                Jst = J[STANCE_ROWS, :]
                opti.subject_to((fid(q, v, a) - B @ u - Jst.T @ f) / SCALE_TORQUE == 0)
                opti.subject_to((Jst @ a + fjd(q, v)[STANCE_ROWS]) / SCALE_A == 0)
                opti.subject_to(opti.bounded(self.q_lo, q, self.q_hi))
                opti.subject_to(opti.bounded(-1, Us[:, k], 1))
                opti.subject_to(Us[4, k] == 0)  # passive stance ankle
                fs = Fs[:, k]
                fz = fs[2] + fs[4]
                opti.subject_to(fs[2] >= 0)
                opti.subject_to(fs[4] >= 0)
                opti.subject_to(opti.bounded(-mu * fz, fs[0], mu * fz))
                opti.subject_to(opti.bounded(-mu * fz, fs[1] + fs[3], mu * fz))
                pts = ffeet(q)
                tau = k / N
                if 0 < k < N:
                    shape = np.sin(np.pi * tau)
                    lift = r + o.clearance * (shape**2 if o.clearance_profile == "sine2" else shape)
                    opti.subject_to(pts[8] >= lift)
                    opti.subject_to(pts[11] >= lift)
                    if tau >= 1.0 - o.landing_fraction:
                        dk = J @ v
                        opti.subject_to(dk[8] >= -o.landing_speed)
                        opti.subject_to(dk[11] >= -o.landing_speed)
                if 0 < k < N:
                    opti.subject_to(pts[7] <= -o.min_width)
                    opti.subject_to(pts[10] <= -o.min_width)
                else:
                    # the foot is level along x at lift-off and touch-down (toe y = heel
                    # y): one row for its centre, so that an active width does not give
                    # two dependent rows (which stalled IPOPT on wide side steps)
                    opti.subject_to(pts[7] + pts[10] <= -2 * o.min_width)
                cost += h * ca.sumsqr(Us[:, k]) + h * 1e-5 * ca.sumsqr(a)
                cost += h * (10 * ca.sumsqr(q[3:6]) + 5 * (q[7] ** 2 + q[12] ** 2))
                if k < N:
                    q1, v1, a1 = Q[:, k + 1], V[:, k + 1], A[:, k + 1]
                    opti.subject_to(q1 == q + h * v + h * h / 6 * (2 * a + a1))
                    opti.subject_to(v1 == v + h / 2 * (a + a1))
            # first node: stance toe at the origin of the step's frame
            p0 = ffeet(Q[:, 0])
            opti.subject_to(p0[0] == C.FOOT_HALF_LENGTH)
            opti.subject_to(p0[1] == 0)
            # last node: swing foot lands level, moving down
            qN, vN = Q[:, N], V[:, N]
            pN = ffeet(qN)
            opti.subject_to(pN[8] == r)
            opti.subject_to(pN[11] == r)
            opti.subject_to(pN[7] == pN[10])
            JN = fjac(qN)
            dN = JN @ vN
            opti.subject_to(opti.bounded(-o.landing_speed, dN[8], -0.05))
            opti.subject_to(opti.bounded(-o.landing_speed, dN[11], -0.05))
            # plastic impact of the swing foot
            Jsw = JN[SWING_ROWS, :]
            opti.subject_to((fmass(qN) @ (Vp - vN) - Jsw.T @ Lam) / SCALE_IMPULSE == 0)
            opti.subject_to(Jsw @ Vp == 0)
            opti.subject_to(Ls[2] >= 0)
            opti.subject_to(Ls[4] >= 0)
            cost += 10 * ca.sumsqr(Lam) / (mg * T) ** 2
            # average velocity of the step
            opti.subject_to(Q[0, N] - Q[0, 0] == vel[0] * T)
            opti.subject_to(Q[1, N] - Q[1, 0] == vel[1] * T)
        # periodicity through the mirror map (all but x, y of the pelvis)
        for s in range(n_steps):
            Q, V, _, _, _, Vp, _ = steps[s]
            Qn, Vn = steps[(s + 1) % n_steps][0], steps[(s + 1) % n_steps][1]
            mq = mirror16(Q[:, N])
            mv = mirror16(Vp)
            for i in range(2, N_RIGID):
                opti.subject_to(Qn[i, 0] == mq[i])
            opti.subject_to(Vn[:, 0] == mv)
        opti.minimize(cost)
        opti.solver("ipopt", self._ipopt_options(verbose))
        return _Problem(opti, steps, raw, params, cost)

    def _ipopt_options(self, verbose: bool) -> dict:
        o = self.opt
        return {
            "ipopt.max_iter": o.max_iter,
            "ipopt.tol": o.tol,
            "ipopt.print_level": 5 if verbose else 0,
            "print_time": False,
            "ipopt.acceptable_tol": o.acceptable_tol,
            "ipopt.acceptable_constr_viol_tol": o.acceptable_constr_viol_tol,
            "ipopt.acceptable_compl_inf_tol": 1e-5,
            "ipopt.acceptable_iter": 10,
            "ipopt.mu_strategy": o.mu_strategy,
            "expand": True,
        }

    # ------------------------------------------------------------------ solve
    def solve(
        self,
        velocities: list[tuple[float, float]],
        guesses: list[dict[str, np.ndarray]] | None = None,
        verbose: bool = False,
    ) -> GaitResult:
        """Solve a periodic chain of left-stance steps; step ``i`` is followed by the
        mirror of step ``i + 1`` (cyclically).

        Args:
            velocities: per step the target pelvis velocity ``(vx, vy)`` [m/s] of that
                (left-stance) step.
            guesses: per step a dict as from :meth:`initial_guess` (default: crude).
            verbose: print IPOPT's iterations.
        """
        o = self.opt
        N, T = o.intervals, o.step_time
        n_steps = len(velocities)
        guesses = guesses or [self.initial_guess(vel) for vel in velocities]
        key = (n_steps, verbose)
        if key not in self._problems:
            self._problems[key] = self._build(n_steps, verbose)
        prob = self._problems[key]
        opti = prob.opti
        scale = (1.0, 1.0, SCALE_A, self.u_max[:, None], SCALE_F, 1.0, SCALE_IMPULSE)
        names = ("q", "v", "a", "u", "f", "v_post", "impulse")
        for s, vel in enumerate(velocities):
            opti.set_value(prob.params[s], np.asarray(vel, dtype=float))
            g = guesses[s]
            for var, name, sc in zip(prob.raw[s], names, scale, strict=True):
                x = np.asarray(g[name], dtype=float)
                opti.set_initial(var, (x.T if x.ndim == 2 else x) / sc)
        t0 = time.perf_counter()
        try:
            sol = opti.solve()
            getter = sol.value
            stats = sol.stats()
        except RuntimeError:
            getter = opti.debug.value
            stats = opti.debug.stats()
        success = stats.get("return_status") in CONVERGED
        dt = time.perf_counter() - t0
        out = []
        tnodes = np.linspace(0.0, T, N + 1)
        for s, vel in enumerate(velocities):
            Q, V, A, U, F, Vp, Lam = prob.steps[s]
            st = StepSolution(
                velocity=(float(vel[0]), float(vel[1])),
                t=tnodes,
                q=np.array(getter(Q)).T,
                v=np.array(getter(V)).T,
                a=np.array(getter(A)).T,
                u=np.array(getter(U)).T,
                f=np.array(getter(F)).T,
                v_post=np.array(getter(Vp)).ravel(),
                impulse=np.array(getter(Lam)).ravel(),
            )
            self.fit_outputs(st)
            out.append(st)
        return GaitResult(
            steps=out,
            success=success,
            status=str(stats.get("return_status", "")),
            cost=float(getter(prob.cost)),
            iterations=int(stats.get("iter_count", -1)),
            solve_time=dt,
        )

    def fit_outputs(self, step: StepSolution) -> None:
        """Fill ``outputs``, ``alpha`` and ``fit_rms`` of ``step`` (see :func:`fit_outputs`)."""
        fit_outputs(step, self.opt.degree)


_OUTPUT_FN: dict[str, ca.Function] = {}


def _output_fn() -> ca.Function:
    if not _OUTPUT_FN:
        z = ca.SX.sym("z", 12)
        y = outputs_left_stance(z)
        _OUTPUT_FN["f"] = ca.Function("y_and_J", [z], [y, ca.jacobian(y, z)])
    return _OUTPUT_FN["f"]


def fit_outputs(step: StepSolution, degree: int = 6) -> None:
    """Bézier fit of the outputs over ``tau``: exact position and velocity at both ends.

    The end coefficients follow from ``y(0), ydot(0), y(1), ydot(1)`` (a Bézier curve
    starts at ``alpha_0`` with slope ``M (alpha_1 - alpha_0)``), so the desired outputs
    agree with the impact map at the switch; the inner coefficients are a least-squares
    fit of the node positions. Fills ``step.outputs`` (N + 1, 9), ``step.alpha``
    (9, degree + 1) and ``step.fit_rms`` (9,).
    """
    f = _output_fn()
    z = np.hstack([step.q[:, [5, 4]], step.q[:, 6:16]])
    zd = np.hstack([step.v[:, [5, 4]], step.v[:, 6:16]])
    Y, Yd = [], []
    for zk, zdk in zip(z, zd, strict=True):
        y, J = f(zk)
        Y.append(np.array(y).ravel())
        Yd.append(np.array(J) @ zdk)
    Y, Yd = np.array(Y), np.array(Yd)
    T = float(step.t[-1])
    tau = step.t / T
    M = degree
    Bm = bernstein(M, tau)
    alpha = np.zeros((M + 1, Y.shape[1]))
    alpha[0] = Y[0]
    alpha[1] = Y[0] + Yd[0] * T / M
    alpha[M] = Y[-1]
    alpha[M - 1] = Y[-1] - Yd[-1] * T / M
    fixed = [0, 1, M - 1, M]
    free = [i for i in range(M + 1) if i not in fixed]
    rhs = Y - Bm[:, fixed] @ alpha[fixed]
    sol, *_ = np.linalg.lstsq(Bm[:, free], rhs, rcond=None)
    alpha[free] = sol
    step.outputs = Y
    step.alpha = alpha.T.copy()
    step.fit_rms = np.sqrt(np.mean((Bm @ alpha - Y) ** 2, axis=0))
