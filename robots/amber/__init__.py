"""AMBER-3M: a planar five-link biped with point feet, walking under the paper's CLF-QP+.

Pieces (one concept per module):

* :mod:`~robots.amber.constants` -- masses, lengths, inertias, limits (sources stated);
* :mod:`~robots.amber.model` -- the project's MJCF (``data/amber.xml``; regenerate with
  ``python -m robots.amber.model``), floating in the sagittal plane, point feet;
* :mod:`~robots.amber.dynamics` -- Pinocchio from that file, stance foot as a holonomic
  constraint;
* :mod:`~robots.amber.symbolic` -- the same robot's Lagrangian in CasADi (pinned and
  extended models, plastic impact) for the gait optimizer;
* :mod:`~robots.amber.gait_optimizer` -- HZD gait design with IPOPT; the package gait
  ``data/gait.json`` comes from ``python -m robots.amber.gait_optimizer`` (about 20 s);
* :mod:`~robots.amber.gait`, :mod:`~robots.amber.outputs`, :mod:`~robots.amber.controller`
  -- Bézier virtual constraints, outputs with their Lie derivatives, the CLF-QP+ with
  ``Q(a)``, ``epsilon``, ``w_Vdot``;
* :mod:`~robots.amber.hardware` -- sensing, actuation and plant deviations (encoders,
  filtered velocity, delay, friction, torso mass);
* :mod:`~robots.amber.simulate` -- one MuJoCo episode -> :class:`robots.trajectory.Trajectory`.

The Gymnasium environment is ``gains_gym/AmberGains-v0`` (:mod:`gains_gym.envs.amber`);
benchmarks: ``python benchmarks/amber_speed.py`` and ``python benchmarks/amber_landscape.py``.
"""
