"""HZD gait design for AMBER-3M with CasADi + IPOPT.

Regenerate the package's gait (about ten seconds on one core)::

    python -m robots.amber.gait_optimizer --out robots/amber/data/gait.json

Formulation (multiple shooting on the hybrid zero dynamics of the pinned 5-DOF model):

* virtual constraints ``[q_sk, q_sh, q_nsh, q_nsk] = bezier(alpha, s)`` (degree ``M``)
  over the phase ``s = (p_hip_x - p_min) / (p_max - p_min)``; with them, the configuration
  is a closed-form function ``q(s)`` (``q_sf`` from the hip position, see :func:`_config`),
  and the unactuated row of ``D qdd + H = B u`` gives the zero dynamics
  ``d zeta / ds = -(2 k1(s) zeta + k2(s)) / k3(s)`` in ``zeta = sdot^2 / 2``;
* decision variables: ``alpha`` (4, M+1), ``p_min``, ``p_max`` and ``zeta`` at ``N + 1``
  phase nodes, joined by RK4 shooting constraints;
* impact: plastic, rigid (:meth:`PlanarAmber.impact`), then relabeling; HZD invariance
  asks ``q+ = q(0)`` and ``qd+ = q'(0) sdot+``; periodicity ``zeta_0 = delta^2 zeta_N``;
  the zero-dynamics Poincaré multiplier ``delta^2 exp(-int 2 k1/k3 ds)`` is bounded
  below 1 (a stable orbit);
* path constraints at every node: torques within ``torque_fraction * torque_limit``,
  stance foot normal force ``>= min_normal_force`` and friction ``|F_x| <= mu F_z``,
  swing-foot clearance ``>= clearance * (4 s (1 - s))^2``, joint limits, torso pitch, a
  positive phase rate; at the strike: swing foot on the ground moving down, the impulse
  inside the friction cone and the trailing foot lifting off;
* step time and speed within bounds; cost: integral of ``|u|^2 dt`` per metre.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import asdict, dataclass

import casadi as ca
import numpy as np
from scipy.special import comb

from gains_core.errors import InvalidConfiguration
from robots.amber.constants import DEFAULT_PARAMETERS, AmberParameters
from robots.amber.gait import GAIT_PATH, Gait
from robots.amber.symbolic import PlanarAmber, relabel_matrix

__all__ = ["GaitOptions", "optimize_gait", "main"]

# Output order [stance knee, stance hip, swing hip, swing knee] -> the same joints after
# the legs swap roles.
_SWAP = [3, 2, 1, 0]


@dataclass(frozen=True)
class GaitOptions:
    """Design choices of the gait optimization.

    Attributes:
        degree: Bézier degree ``M`` of the virtual constraints.
        nodes: shooting intervals ``N`` over the phase.
        step_time: allowed step duration ``(min, max)`` [s].
        speed: allowed average speed ``(min, max)`` [m/s].
        hip_travel: allowed ``p_max`` range [m] (hip ahead of the stance foot at the strike).
        torque_fraction: share of the torque limit the gait may use (the rest is left to
            feedback).
        friction: friction coefficient assumed by the gait (below the simulated 0.6).
        min_normal_force: least stance-foot normal force [N].
        clearance: swing-foot height at mid-step [m] (a ``(4 s (1 - s))^2`` profile).
        strike_velocity: allowed swing-foot vertical velocity at the strike ``(min, max)``
            [m/s] (negative: moving down).
        strike_forward_velocity: allowed swing-foot horizontal velocity at the strike [m/s].
        max_multiplier: bound on the zero-dynamics Poincaré multiplier (< 1: stable).
        torso_pitch: bound on the torso angle from vertical [rad].
        knee_range: knee range used by the gait [rad] (inside the joint limits).
        hip_limit: hip range used by the gait [rad].
        max_iter: IPOPT iteration limit.
    """

    degree: int = 5
    nodes: int = 30
    step_time: tuple[float, float] = (0.45, 0.55)
    speed: tuple[float, float] = (0.55, 0.8)
    hip_travel: tuple[float, float] = (0.12, 0.22)
    torque_fraction: float = 0.6
    friction: float = 0.4
    min_normal_force: float = 40.0
    clearance: float = 0.04
    strike_velocity: tuple[float, float] = (-0.6, -0.05)
    strike_forward_velocity: tuple[float, float] = (-0.5, 0.5)
    max_multiplier: float = 0.85
    torso_pitch: float = 0.3
    knee_range: tuple[float, float] = (0.05, 1.3)
    hip_limit: float = 1.2
    max_iter: int = 500

    def __post_init__(self) -> None:
        if self.degree < 3 or self.nodes < 8:
            raise InvalidConfiguration("Gait needs degree >= 3 and nodes >= 8.")
        for name in (
            "step_time",
            "speed",
            "hip_travel",
            "strike_velocity",
            "strike_forward_velocity",
            "knee_range",
        ):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise InvalidConfiguration(f"GaitOptions.{name} must be (low, high), got {lo, hi}.")


def _bezier_ca(alpha, s):
    """Bézier curve of casadi coefficients ``alpha`` (4, M+1) at scalar ``s``."""
    m = alpha.shape[1] - 1
    out = 0
    for k in range(m + 1):
        out = out + comb(m, k) * s**k * (1 - s) ** (m - k) * alpha[:, k]
    return out


def _config(y, p, params: AmberParameters):
    """Pinned ``q`` (5) from the outputs ``y`` (4) and the hip position ``p`` [m].

    Solves ``-(L_s sin q_sf + L_t sin(q_sf + q_sk)) = p`` in closed form.
    """
    ls, lt = params.shank_length, params.thigh_length
    k = y[0]
    a = ls + lt * ca.cos(k)
    b = lt * ca.sin(k)
    r = ca.sqrt(a**2 + b**2)
    q_sf = ca.asin(-p / r) - ca.atan2(b, a)
    return ca.vertcat(q_sf, y)


class _Problem:
    """Symbolic pieces shared by the NLP and the post-processing."""

    def __init__(self, params: AmberParameters, options: GaitOptions):
        self.params = params
        self.options = options
        self.model = PlanarAmber(params)
        M = options.degree
        s = ca.SX.sym("s")
        alpha = ca.SX.sym("alpha", 4, M + 1)
        pmin = ca.SX.sym("pmin")
        pmax = ca.SX.sym("pmax")
        zeta = ca.SX.sym("zeta")
        y = _bezier_ca(alpha, s)
        q = _config(y, pmin + s * (pmax - pmin), params)
        dq = ca.jacobian(q, s)
        ddq = ca.jacobian(dq, s)
        D = self.model.D(q)
        G = self.model.G(q)
        coriolis = self.model.H(q, dq) - G  # quadratic in qd: evaluated at qd = q'(s)
        k3 = ca.mtimes(D[0, :], dq)
        k1 = ca.mtimes(D[0, :], ddq) + coriolis[0]
        k2 = G[0]
        # The zero dynamics are linear in zeta: dzeta/ds = a(s) zeta + b(s).
        a = -2 * k1 / k3
        b = -k2 / k3
        args = [s, alpha, pmin, pmax]
        self.coeffs = ca.Function("coeffs", args, [a, b])
        sdot = ca.sqrt(2 * zeta)
        dzeta = a * zeta + b
        qd = dq * sdot
        qdd = ddq * sdot**2 + dq * dzeta
        u = (ca.mtimes(D, qdd) + self.model.H(q, qd))[1:]
        force = self.model.stance_force(q, qd, qdd)
        foot = self.model.swing_foot(q)
        foot_v = ca.jtimes(foot, s, ca.SX(1)) * sdot
        self.node = ca.Function(
            "node",
            [*args, zeta],
            [q, qd, u, force, foot, foot_v, k3, self.model.torso_angle(q), a, b],
            [*("s", "alpha", "pmin", "pmax", "zeta")],
            ["q", "qd", "u", "force", "foot", "foot_v", "k3", "torso", "a", "b"],
        )
        self.dq = ca.Function("dq", args, [dq])


def _rk4(z, h, c0, cm, c1):
    """One RK4 step of ``dz/ds = a z + b`` with ``(a, b)`` at the start, middle and end."""
    f = lambda c, zz: c[0] * zz + c[1]  # noqa: E731
    k1 = f(c0, z)
    k2 = f(cm, z + h / 2 * k1)
    k3 = f(cm, z + h / 2 * k2)
    k4 = f(c1, z + h * k3)
    return z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _initial_guess(params: AmberParameters, options: GaitOptions):
    """A symmetric double-support posture at the strike, linear joint motion between the
    relabeled ends, a swing-knee bump, and a constant phase rate."""
    ls, lt = params.shank_length, params.thigh_length
    p = 0.5 * sum(options.hip_travel)
    knee = 0.2

    def leg(pos):
        a = ls + lt * np.cos(knee)
        b = lt * np.sin(knee)
        th1 = np.arcsin(-pos / np.hypot(a, b)) - np.arctan2(b, a)
        return th1, th1 + knee

    _, th2 = leg(p)  # stance leg, hip ahead of the foot
    _, ph2 = leg(-p)  # swing leg (upward angles), foot ahead of the hip
    end = np.array([knee, -th2, -ph2, knee])  # torso upright at the strike
    start = end[_SWAP]
    M = options.degree
    w = np.linspace(0.0, 1.0, M + 1)
    alpha = start[:, None] * (1 - w) + end[:, None] * w
    bump = np.sin(np.pi * w) ** 2
    alpha[3] += 0.9 * bump
    alpha[0] += 0.1 * bump
    sdot = 1.0 / np.mean(options.step_time)
    return alpha, -p, p, 0.5 * sdot**2


@dataclass
class _Transcription:
    """The gait's NLP before its solve: the CasADi ``opti`` with every constraint, its
    variables and the expressions the gait is read from."""

    opti: ca.Opti
    alpha: ca.MX  # (4, M + 1) Bézier coefficients
    pmin: ca.MX  # phase start [m]
    pmax: ca.MX  # phase end [m]
    sdot: ca.MX  # (N + 1,) phase rate at the nodes [1/s]
    qd_ext: ca.MX  # (7,) post-impact velocity of the extended model
    impulse: ca.MX  # (2,) impact impulse [N s]
    sgrid: np.ndarray  # (N + 1,) phase nodes
    nodes: list  # per node: q, qd, u, force, foot, foot_v, k3, torso, c1, c2
    cost: ca.MX  # integral of |u|^2 dt over the step [N^2 m^2 s]
    step_time: ca.MX  # [s]
    step_length: ca.MX  # [m]
    delta: ca.MX  # phase-rate ratio across the impact
    multiplier: ca.MX  # the zero dynamics' Poincaré multiplier


def _transcribe(pb: _Problem, params: AmberParameters, options: GaitOptions) -> _Transcription:
    """Build the NLP (see the module docstring): the path constraints at every node, the
    zero dynamics' shooting, the impact and periodicity, the limits and the cost."""
    M, N = options.degree, options.nodes
    opti = ca.Opti()
    alpha = opti.variable(4, M + 1)
    pmin = opti.variable()
    pmax = opti.variable()
    sdot = opti.variable(N + 1)  # phase rate at the nodes [1/s]
    zeta = 0.5 * sdot**2
    sgrid = np.linspace(0.0, 1.0, N + 1)
    nodes = _path_constraints(opti, pb, params, options, sgrid, alpha, pmin, pmax, sdot, zeta)
    cost, step_time, log_decay = _shooting(
        opti, pb, options, sgrid, nodes, alpha, pmin, pmax, sdot, zeta
    )
    qd_ext = opti.variable(7)
    impulse = opti.variable(2)
    step_length, delta = _impact_and_periodicity(
        opti, pb, options, nodes, alpha, pmin, pmax, sdot, qd_ext, impulse
    )
    multiplier = delta**2 * ca.exp(log_decay)
    opti.subject_to(multiplier <= options.max_multiplier)
    opti.subject_to(opti.bounded(options.step_time[0], step_time, options.step_time[1]))
    opti.subject_to(step_length >= options.speed[0] * step_time)
    opti.subject_to(step_length <= options.speed[1] * step_time)
    opti.subject_to(opti.bounded(options.hip_travel[0], pmax, options.hip_travel[1]))
    # Joint limits through the convex hull of the Bézier coefficients.
    for row in (0, 3):
        opti.subject_to(opti.bounded(options.knee_range[0], alpha[row, :], options.knee_range[1]))
    for row in (1, 2):
        opti.subject_to(opti.bounded(-options.hip_limit, alpha[row, :], options.hip_limit))
    opti.minimize(cost / step_length)
    return _Transcription(
        opti, alpha, pmin, pmax, sdot, qd_ext, impulse, sgrid, nodes, cost, step_time,
        step_length, delta, multiplier,
    )  # fmt: skip


def _path_constraints(opti, pb, params, options, sgrid, alpha, pmin, pmax, sdot, zeta) -> list:
    """The node expressions, with torques, contact forces, torso pitch, phase direction and
    rate and swing-foot clearance constrained at each node (``zeta = sdot^2 / 2``)."""
    lim_u = options.torque_fraction * params.torque_limit
    mu = options.friction
    nodes = []
    for k, s in enumerate(sgrid):
        n = pb.node(s, alpha, pmin, pmax, zeta[k])
        nodes.append(n)
        q, qd, u, force, foot, foot_v, k3, torso, _, _ = n
        opti.subject_to(opti.bounded(-lim_u, u, lim_u))
        opti.subject_to(force[1] >= options.min_normal_force)
        opti.subject_to(force[0] <= mu * force[1])
        opti.subject_to(-force[0] <= mu * force[1])
        opti.subject_to(opti.bounded(-options.torso_pitch, torso, options.torso_pitch))
        # k3 = D[0, :] q'(s) < 0: q_sf decreases as the hip moves ahead of the foot.
        opti.subject_to(k3 <= -0.05)
        opti.subject_to(sdot[k] >= 0.5)
        if 0 < k < len(sgrid) - 1:
            opti.subject_to(foot[1] >= options.clearance * (4 * s * (1 - s)) ** 2)
    return nodes


def _shooting(opti, pb, options, sgrid, nodes, alpha, pmin, pmax, sdot, zeta):
    """RK4 shooting of the zero dynamics between the nodes; returns the step's cost
    (integral of ``|u|^2 dt``), its time [s] and the log of the homogeneous decay."""
    N = options.nodes
    h = 1.0 / N
    cost = 0
    step_time = 0
    log_decay = 0
    mids = [pb.coeffs(sgrid[k] + h / 2, alpha, pmin, pmax) for k in range(N)]
    for k in range(N):
        c0, c1 = nodes[k][8:10], nodes[k + 1][8:10]
        opti.subject_to(zeta[k + 1] == _rk4(zeta[k], h, c0, mids[k], c1))
        # Exact for a constant phase acceleration within the interval.
        dt = 2 * h / (sdot[k] + sdot[k + 1])
        step_time += dt
        uk, uk1 = nodes[k][2], nodes[k + 1][2]
        cost += 0.5 * (ca.sumsqr(uk) + ca.sumsqr(uk1)) * dt
        # Homogeneous part of the zero dynamics over the step (Simpson).
        log_decay += h / 6 * (c0[0] + 4 * mids[k][0] + c1[0])
    return cost, step_time, log_decay


def _impact_and_periodicity(opti, pb, options, nodes, alpha, pmin, pmax, sdot, qd_ext, impulse):
    """The strike at ``s = 1`` (plastic, on the extended model, as implicit constraints: no
    symbolic inverse), the relabeling, and position and velocity periodicity (HZD
    invariance); returns the step length [m] and the phase-rate ratio across the impact."""
    M, N = options.degree, options.nodes
    model = pb.model
    mu = options.friction
    q_end, qd_end, *_ = nodes[N]
    foot_end, foot_v_end = nodes[N][4], nodes[N][5]
    R = relabel_matrix()
    De = model.D_ext(ca.vertcat(0, 0, q_end))
    E = model.swing_foot_jacobian(q_end)
    opti.subject_to(ca.mtimes(De, qd_ext - ca.vertcat(0, 0, qd_end)) == ca.mtimes(E.T, impulse))
    opti.subject_to(ca.mtimes(E, qd_ext) == 0)
    q_plus = ca.mtimes(R, q_end)
    qd_plus = ca.mtimes(R, qd_ext[2:])
    step_length = foot_end[0]
    opti.subject_to(foot_end[1] == 0)
    opti.subject_to(
        opti.bounded(options.strike_velocity[0], foot_v_end[1], options.strike_velocity[1])
    )
    lo, hi = options.strike_forward_velocity
    opti.subject_to(opti.bounded(lo, foot_v_end[0], hi))
    opti.subject_to(impulse[1] >= 0)
    opti.subject_to(impulse[0] <= mu * impulse[1])
    opti.subject_to(-impulse[0] <= mu * impulse[1])
    opti.subject_to(qd_ext[1] >= 0.05)  # the trailing foot leaves the ground
    # Position periodicity: joints from the Bézier ends, the phase from the geometry.
    opti.subject_to(alpha[:, 0] == alpha[_SWAP, M])
    opti.subject_to(pmin == pmax - step_length)
    # Velocity periodicity (HZD invariance), the phase rate after impact from the hip.
    dq0 = pb.dq(0.0, alpha, pmin, pmax)
    sdot_plus = model.hip_velocity(q_plus, qd_plus)[0] / (pmax - pmin)
    opti.subject_to(qd_plus[1:] == dq0[1:] * sdot_plus)
    opti.subject_to(sdot[0] == sdot_plus)
    return step_length, sdot_plus / sdot[N]


def _solve(tr: _Transcription, params: AmberParameters, options: GaitOptions, verbose: bool):
    """IPOPT from :func:`_initial_guess`; the CasADi solution.

    Raises:
        InvalidConfiguration: IPOPT did not find a feasible gait.
    """
    opti = tr.opti
    a0, pmin0, pmax0, z0 = _initial_guess(params, options)
    opti.set_initial(tr.alpha, a0)
    opti.set_initial(tr.pmin, pmin0)
    opti.set_initial(tr.pmax, pmax0)
    opti.set_initial(tr.sdot, np.sqrt(2 * z0))
    opti.set_initial(tr.qd_ext, np.zeros(7))
    opti.set_initial(tr.impulse, [0.0, 20.0])
    opti.solver(
        "ipopt",
        {"print_time": False, "expand": True},
        {"max_iter": options.max_iter, "print_level": 5 if verbose else 0, "tol": 1e-8},
    )
    try:
        return opti.solve()
    except RuntimeError as exc:
        stats = opti.stats()
        if verbose:
            g = np.asarray(opti.debug.value(opti.g)).ravel()
            lbg = np.asarray(opti.debug.value(opti.lbg)).ravel()
            ubg = np.asarray(opti.debug.value(opti.ubg)).ravel()
            viol = np.maximum(lbg - g, g - ubg)
            for i in np.argsort(-viol)[:8]:
                if viol[i] > 1e-6:
                    print(f"violated by {viol[i]:.3g}: {opti.debug.g_describe(int(i))}")  # noqa: T201
        raise InvalidConfiguration(
            f"Gait optimization failed ({stats.get('return_status')}); relax GaitOptions "
            f"(step_time, speed, torque_fraction, clearance) and retry."
        ) from exc


def _gait(tr: _Transcription, sol, params: AmberParameters, options: GaitOptions, t_start) -> Gait:
    """The :class:`Gait` of a solution: its coefficients, the orbit at the nodes, a report."""
    val = sol.value
    stats = sol.stats()
    samples = {k: [] for k in ("s", "q", "qd", "u", "force", "swing_height")}
    for s, node in zip(tr.sgrid, tr.nodes, strict=True):
        q, qd, u, force, foot, *_ = (np.asarray(val(x)).ravel() for x in node)
        samples["s"].append(s)
        samples["q"].append(q)
        samples["qd"].append(qd)
        samples["u"].append(u)
        samples["force"].append(force)
        samples["swing_height"].append(foot[1])
    sd = np.asarray(val(tr.sdot)).ravel()
    h = 1.0 / options.nodes
    samples["t"] = np.concatenate([[0.0], np.cumsum(2 * h / (sd[:-1] + sd[1:]))])
    info = {
        "solver": "ipopt",
        "status": stats.get("return_status"),
        "iterations": int(stats.get("iter_count", -1)),
        "cost_per_metre": float(val(tr.cost / tr.step_length)),
        "poincare_multiplier": float(val(tr.multiplier)),
        "impact_velocity_ratio": float(val(tr.delta)),
        "impulse": np.asarray(val(tr.impulse)).ravel().tolist(),
        "runtime_s": time.perf_counter() - t_start,
        "options": asdict(options),
        "torque_limit": params.torque_limit,
        "command": "python -m robots.amber.gait_optimizer",
    }
    return Gait(
        alpha=np.asarray(val(tr.alpha)),
        p_min=float(val(tr.pmin)),
        p_max=float(val(tr.pmax)),
        step_time=float(val(tr.step_time)),
        step_length=float(val(tr.step_length)),
        samples={k: np.asarray(v) for k, v in samples.items()},
        info=info,
    )


def optimize_gait(
    params: AmberParameters = DEFAULT_PARAMETERS,
    options: GaitOptions | None = None,
    *,
    verbose: bool = False,
) -> Gait:
    """Design a periodic HZD gait; returns it with the orbit samples and solver report.

    Raises:
        InvalidConfiguration: IPOPT did not find a feasible gait (the message says why).
    """
    options = options or GaitOptions()
    t_start = time.perf_counter()
    transcription = _transcribe(_Problem(params, options), params, options)
    sol = _solve(transcription, params, options, verbose)
    return _gait(transcription, sol, params, options, t_start)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Optimize the AMBER-3M HZD gait.")
    parser.add_argument("--out", default=str(GAIT_PATH), help="gait JSON to write")
    parser.add_argument("--degree", type=int, default=GaitOptions.degree)
    parser.add_argument("--nodes", type=int, default=GaitOptions.nodes)
    parser.add_argument("--verbose", action="store_true", help="print IPOPT's log")
    args = parser.parse_args(argv)
    gait = optimize_gait(
        options=GaitOptions(degree=args.degree, nodes=args.nodes), verbose=args.verbose
    )
    path = gait.save(args.out)
    i = gait.info
    print(
        f"{path}: {i['status']} in {i['iterations']} iterations, {i['runtime_s']:.1f} s; "
        f"step {gait.step_length:.3f} m in {gait.step_time:.3f} s ({gait.speed:.3f} m/s), "
        f"Poincare multiplier {i['poincare_multiplier']:.3f}, "
        f"peak torque {np.abs(gait.samples['u']).max():.1f} N m"
    )


if __name__ == "__main__":
    main()
