"""The contact chain of the swab tool: stem bending + wet sponge + surface, with friction.

Public API (contract fixed by the lead):

* :func:`simulate_contact` — ``(kin, params, rng) -> ContactResult``: the per-sample,
  history-dependent chain over one trial, in the surface frame S;
* :func:`static_penetration` — ``(force_n, tilt, params) -> depth``: the quasi-static
  inverse, for the motion planner to plan a press.

One module per effect, each with its parameters and effect switches: ``stem`` (bending,
TPU viscoelasticity), ``sponge`` (nonlinear stiffness, relaxation, hysteresis,
stiffening), ``surface`` (compliance, texture, impacts), ``friction`` (load-dependent μ,
Stribeck, stick-slip), ``distribution`` (the FSR load-distribution factor η), ``chain``
(the compiled per-sample solve) on top of ``element`` (the shared element model).

Simplifications, on purpose: the stem is massless and follows small-deflection beam
theory (stretched for the soft TPU stem at high force; its tip rotation is capped for η);
friction does not feed back into the stem's normal deflection (for a tilted flexible stick
that coupling can jam at low tilt); the tool axis is u = (sin θ cos φ, sin θ sin φ, cos θ)
for ``tilt`` θ and ``tilt_axis_angle`` φ, as in ``physics.motion``.
"""

from physics.contact.model import simulate_contact
from physics.contact.static import static_penetration

__all__ = ["simulate_contact", "static_penetration"]
