"""Platform moves: acceleration profiles, the tool's residual vibration, input shaping.

- :mod:`~platvib.apps.move.profiles`: rest-to-rest moves, CSV profiles, shaped profiles.
- :mod:`~platvib.apps.move.response`: the exact time response (modal, first-order hold).
- :mod:`~platvib.apps.move.shapers`: ZV, ZVD, EI, two-hump EI and the optimised shaper.
- :mod:`~platvib.apps.move.plan`: :func:`plan_move`, the shaped move at one pose.
- :mod:`~platvib.apps.move.jerk`: ruckig's jerk-limited moves (optional: ``pip install ".[move]"``).
"""

from platvib.apps.move.plan import MoveResult, plan_move

__all__ = ["MoveResult", "plan_move"]
