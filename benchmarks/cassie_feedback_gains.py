"""What Cassie's tuned Q entries mean as feedback: the PD gains the ID-CLF-QP+ applies.

The ID-CLF-QP+'s output and ``Vdot`` terms combine into one squared residual (see
:mod:`robots.control.id_clf_qp`): the commanded output acceleration is
``ydd_d - (w_vdot / w_out) G' P_eps eta``, a PD law with the gains ``K = G' P_eps``
(``P_eps`` from the CARE of the double integrator with ``Q(a)``, scaled by ``epsilon``).
For the paper's learned gains and the corners of its box this prints, per tuned output,
``Kp`` [1/s^2] and ``Kd`` [1/s] (the diagonal of ``K``, with ``w_vdot / w_out`` folded in)
and their ratios to the all-low corner: how far apart, as feedback, the actions are that
the landscape compares (``python benchmarks/cassie_landscape.py``). No simulation; run::

    python benchmarks/cassie_feedback_gains.py [--json out.json]
"""

from __future__ import annotations

import argparse
import json


def feedback_gains(gains, epsilon: float, ratio: float):
    """``(Kp (6,), Kd (6,))`` of the six tuned outputs for the 12 tuned Q entries."""
    import numpy as np

    from robots.cassie.controller import q_diagonal
    from robots.control.clf import ResClf

    P = ResClf.from_gains(q_diagonal(np.asarray(gains, float)), epsilon).P_eps
    n = P.shape[0] // 2
    K = ratio * P[n:, :]  # G' P_eps with G = [0; I]
    return np.diag(K[:, :n])[:6], np.diag(K[:, n:])[:6]


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", default=None)
    args = parser.parse_args(argv)

    from gains_core.spaces import cassie_space
    from gains_gym.envs.cassie import PAPER_GAINS_IN_BOX
    from robots.cassie.controller import ControllerConfig
    from robots.cassie.outputs import OUTPUT_NAMES, TUNED

    cfg = ControllerConfig()
    ratio = cfg.weights.vdot / cfg.weights.output
    space = cassie_space()
    actions = {"all-low": space.low, "learned": PAPER_GAINS_IN_BOX, "all-high": space.high}
    report: dict = {"epsilon": cfg.epsilon, "vdot_over_output": ratio, "actions": {}}
    low_kp, low_kd = feedback_gains(space.low, cfg.epsilon, ratio)
    names = OUTPUT_NAMES[TUNED]
    print(f"feedback gains of the ID-CLF-QP+ (epsilon {cfg.epsilon}, w_vdot/w_out {ratio:g})")
    print(f"  {'output':<18}" + "".join(f"{a:>22}" for a in actions))
    rows = {a: feedback_gains(g, cfg.epsilon, ratio) for a, g in actions.items()}
    for i, name in enumerate(names):
        cells = []
        for a in actions:
            kp, kd = rows[a][0][i], rows[a][1][i]
            cells.append(f"{kp:8.0f} /{kd:5.1f} ({kp / low_kp[i]:.2f}x)")
        print(f"  {name:<18}" + "".join(f"{c:>22}" for c in cells))
    print("  (Kp [1/s^2] / Kd [1/s], Kp's ratio to the all-low corner's)")
    for a, (kp, kd) in rows.items():
        report["actions"][a] = {
            "gains": [float(x) for x in actions[a]],
            "kp": kp.tolist(),
            "kd": kd.tolist(),
            "kp_over_low": (kp / low_kp).tolist(),
            "kd_over_low": (kd / low_kd).tolist(),
        }
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return report


if __name__ == "__main__":
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # as a file: `benchmarks.`
    from benchmarks._cli import run_command

    run_command(main)
