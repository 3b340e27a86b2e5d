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
"""

from physics.contact.model import ChainParams, simulate_contact
from physics.contact.static import static_penetration

__all__ = ["ChainParams", "simulate_contact", "static_penetration"]
