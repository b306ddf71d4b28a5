"""Estimation: what the loop learns from the plant.

* :mod:`~pinnpce.smpc.estimation.measurement`: sensors, seeded noise, state estimates;
* :mod:`~pinnpce.smpc.estimation.xi_posterior`: p(ξ | y_0:k) through the PINN-PCE surrogate;
* :mod:`~pinnpce.smpc.estimation.posterior_maps`: one-step maps at the posterior's nodes.

May import :mod:`pinnpce.smpc.prediction` only.
"""
