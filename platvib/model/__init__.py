"""The description of a robot: model files, D-H and URDF arms, the Pinocchio model, the platform.

Lowest layer of platvib: it imports nothing from :mod:`platvib.analysis`, :mod:`platvib.apps`,
:mod:`platvib.plot` or :mod:`platvib.cli`.
"""

__all__: list[str] = []
