"""Prediction: one-step maps of the node states and the moments they give.

* :mod:`~pinnpce.smpc.prediction.predictor`: :class:`MomentPredictor` and the Protocols of a
  map's optional abilities (``AffineMap``, ``LinearizableMap``, ...);
* :mod:`~pinnpce.smpc.prediction.moments`: node states -> μ, Σ (eqs. smpc_coeff_dyn–smpc_cov_dyn);
* :mod:`~pinnpce.smpc.prediction.shift_map`, :mod:`~pinnpce.smpc.prediction.amplitude_map`,
  :mod:`~pinnpce.smpc.prediction.discretized_map`: the Galilean shift, Taylor–Green amplitude
  and discretized spectral maps (the last imports torch);
* :mod:`~pinnpce.smpc.prediction.reprojection`: a prior-basis PCE re-projected on a posterior basis.

Imports nothing else of :mod:`pinnpce.smpc`.
"""
