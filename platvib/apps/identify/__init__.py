"""Model updating: fit joint and isolator stiffness (and damping) to measured modes at several
poses, say which parameters the data cannot determine, and choose the poses to measure.

Example:
    >>> from platvib.model.spec import load_model
    >>> from platvib.apps.identify import design
    >>> plan = design(load_model("paper").rigid(), 6, candidates=200, n_modes=4)
    >>> plan.poses.shape
    (6, 6)
    >>> bool(plan.d_criterion > plan.random_median_d)
    True
"""

from platvib.apps.identify.data import ModalData, read_modal_csv, write_modal_csv
from platvib.apps.identify.design import design
from platvib.apps.identify.fit import fit, updated_spec
from platvib.apps.identify.sensitivity import PoseModels, select_parameters
from platvib.apps.identify.simulate import simulate_modes

__all__ = [
    "ModalData",
    "PoseModels",
    "design",
    "fit",
    "read_modal_csv",
    "select_parameters",
    "simulate_modes",
    "updated_spec",
    "write_modal_csv",
]
