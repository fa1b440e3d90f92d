"""Isolator design: the stiffness and damping that keep the tool quiet, within a sag limit.

The search minimises the worst case, over a set of arm configurations, of

- ``peak``: the true peak of the tool transmissibility ``|ee_z / ground|`` over a band (the
  largest samples of a frequency grid refined with the model, :mod:`.truepeak`),
- ``rms``: the RMS tool displacement on a random floor (ISO 8608 class at a speed, or any
  :mod:`platvib.analysis.excitation` PSD) over a band,
- ``acc``: the RMS tool acceleration there, or ``wk``: the same weighted by the ISO 2631-1
  W_k filter (:mod:`.weighting`),

over the isolator stiffness ``k`` and damping ratio ``zeta`` (damping
``c = 2 zeta sqrt(k M[z_s, z_s])``), subject to
``k_min <= k <= k_max``, ``zeta_min <= zeta <= zeta_max`` (default [0.05, 1.0]) and the
static sag of the isolator under the sprung weight ``m g / k <= max_sag``. The sag limit
is a lower bound on ``k``, so the feasible set is a box in ``(ln k, zeta)``: a coarse grid,
then bounded Nelder-Mead from the best grid points and a Brent search along every
edge of the box (where the answer usually lies), keeps the best point found.

Speed: the isolator enters the linear model only through the ``z_s`` diagonal entries of
``K`` and ``C`` (``M(q)``, the arm stiffness, the gravity stiffness and the input vectors do
not depend on it). Each configuration is linearised once at a reference isolator, its
responses to the ground and to a unit force on ``z_s`` are solved once per frequency, and
any other ``(k, c)`` follows by the Sherman-Morrison formula

``y = y0 - (E u) kappa x0_s / (1 + kappa u_s)``, ``kappa = (k - k0) + i omega (c - c0)``:

a few complex operations per configuration and frequency, no new linearisation and no
new solve (:mod:`.lowrank`). :meth:`IsolatorDesign.verification` re-linearises the answer
to prove it.

A rocking platform (``motion = "heave-pitch-roll"``) has its mounts on the
``(z_s, pitch_s, roll_s)`` block: the same idea with a rank-3 Woodbury update. There the
search scales every mount together (keeping the ratios of the model's mount stiffnesses;
the total damping is shared in proportion to the mount stiffness), with ``k`` and ``c``
the totals, so that ``m g / k`` is still the heave sag (``mounts="scaled"``, the default).

Symmetric mounts (``mounts="symmetric"``): every mount gets one stiffness and one
damping, ``k / N`` and ``c / N`` with ``N`` mounts, so the mount block is
``K = (k / N) G``, ``C = (c / N) G`` with ``G = sum_i T_i^T T_i``
(:func:`platvib.model.platform.mount_update`). ``k`` and ``c`` stay the totals (the isolator's
heave equivalent): the sag constraint ``m g / sum k`` of the sprung body and the damping
ratio keep their meaning, and the bounds ``k_min``/``k_max`` are on the total.

The ``rms3d`` objective (rocking platforms) is the tool's 3-D RMS displacement
``sqrt(rms_x^2 + rms_y^2 + rms_z^2)`` on a travelling profile over the wheels: the rear
wheels see the front wheels' profile after ``(x_front - x_i) / speed``, left and right
tracks with coherence ``gamma`` (:mod:`platvib.model.platform`). The output PSD
``S (|H_L|^2 + |H_R|^2 + 2 gamma Re H_L conj(H_R))`` equals
``S ((1 + gamma)/2 |H_L + H_R|^2 + (1 - gamma)/2 |H_L - H_R|^2)``: two input columns
(sum and difference of the tracks), solved once per configuration and frequency, then
updated by the same rank-3 Woodbury formula for any candidate. The mounts' damping follows
their stiffness in both mount searches (``C_b = K_b``), so the update is
``Delta = kappa K_b`` with one scalar ``kappa = (k - k0) + i omega (c - c0)`` per frequency:
with ``K_b B = V diag(lambda) V^-1`` decomposed once per node, a candidate costs three
scalar factors ``kappa / (1 + kappa lambda_m)`` and three rank-one terms per node.

Example:
    >>> from platvib.model.spec import load_model
    >>> from platvib.apps.isolation import design_isolator
    >>> result = design_isolator(load_model("paper"), ["default"])  # doctest: +SKIP
    >>> result.stiffness, result.damping_ratio, result.active_constraints  # doctest: +SKIP

The package: :mod:`.inputs` (bounds, the model with an isolator, configurations),
:mod:`.problem` (the prepared problem), :mod:`.lowrank` (the fast evaluators), :mod:`.truepeak`
(refined peaks), :mod:`.weighting` (ISO 2631-1 W_k), :mod:`.search`, :mod:`.report` (figures,
worsened metrics, the table), :mod:`.design` (:func:`design_isolator`), :mod:`.mounts`
(symmetric mounts of a rocking platform).
"""

from platvib.apps.isolation.design import IsolatorDesign, design_isolator
from platvib.apps.isolation.inputs import (
    SearchBounds,
    prepare_spec,
    resolve_configurations,
    sample_configurations,
)
from platvib.apps.isolation.mounts import with_symmetric_mounts
from platvib.apps.isolation.problem import METRICS, OBJECTIVES, TOOL_AXES, IsolatorProblem
from platvib.apps.isolation.report import format_table
from platvib.apps.isolation.search import search
from platvib.apps.isolation.weighting import wk_magnitude

__all__ = [
    "METRICS",
    "OBJECTIVES",
    "TOOL_AXES",
    "IsolatorDesign",
    "IsolatorProblem",
    "SearchBounds",
    "design_isolator",
    "format_table",
    "prepare_spec",
    "resolve_configurations",
    "sample_configurations",
    "search",
    "wk_magnitude",
    "with_symmetric_mounts",
]
