"""Pillars as obstacles (physics.md section 4): geometry queries, the hard contact (reference),
the paper's rule, the adaptive loop, the stepper and the dense references.

- :mod:`.params` -- the ``[obstacles]`` section (:class:`ObstacleParams`), its lattice
  (:class:`ObstacleLattice`) and the Python step-size rule (:class:`AdaptiveStep`);
- :mod:`.geometry` -- node positions and gaps (numba);
- :mod:`.hard` -- hard, frictionless contact inside the implicit step (LCP, physics.md s.4a);
- :mod:`.evans`, :mod:`.evans_step` -- the paper's rule (s.4b) and its attempted step;
- :mod:`.loop` -- the adaptive ensemble loop for either rule;
- :mod:`.stepper` -- :class:`~fiber.contact.stepper.ContactStepper`, the Python face;
- :mod:`.reference` -- dense NumPy references of both steps.

Only :mod:`.params` is imported here (:mod:`fiber.scene` needs it; the stepper needs the scene).
"""
from .params import RULES, AdaptiveStep, ObstacleLattice, ObstacleParams

__all__ = ["RULES", "AdaptiveStep", "ObstacleLattice", "ObstacleParams"]
