# <case>.pde: overrides of the case's defaults (the paper's values live in pinnpce/pdes/<case>.py).
# A key left out keeps the case's paper value. A case you add with new fields adds them here.
$schema: "https://json-schema.org/draft/2020-12/schema"
type: object
properties:
  nu_range:
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
    description: "[low, high] of the uncertain parameter nu (viscosity; KdV dispersion scale): its support
      for the bounded families (legendre: nu ~ U[low, high]; jacobi: (nu - low)/(high - low) ~ Beta(beta+1, alpha+1)),
      its mean -+ one standard deviation for the unbounded ones (hermite: nu ~ N(c, h^2) with c, h the centre and
      half-width; laguerre: nu = s + theta xi, xi ~ Gamma(k, 1), theta = h/sqrt(k), s = c - sqrt(k) h;
      lognormal: nu = exp(mu + sigma xi), sigma^2 = ln(1 + h^2/c^2), mu = ln c - sigma^2/2)"
  family:
    type: string
    enum: [legendre, jacobi, hermite, laguerre, lognormal]
    description: "distribution of nu and of the standard variable xi (must equal quadrature.family); see nu_range
      for each map; jacobi needs jacobi_alpha and jacobi_beta, laguerre needs laguerre_shape."
  jacobi_alpha:
    type: number
    exclusiveMinimum: -1
    description: "family jacobi only: exponent alpha > -1 of the density (1 - xi)^alpha (1 + xi)^beta of xi on
      [-1, 1] (scipy.special.roots_jacobi's alpha; alpha = beta = 0 is uniform)"
  jacobi_beta:
    type: number
    exclusiveMinimum: -1
    description: "family jacobi only: exponent beta > -1 of (1 + xi)^beta (the weight near xi = -1, i.e. nu = low)"
  laguerre_shape:
    type: number
    exclusiveMinimum: 0
    description: "family laguerre only: Gamma shape k > 0 of xi ~ Gamma(k, 1) (generalised Laguerre
      alpha = k - 1; k = 1 is exponential, large k approaches a normal nu)"
  L:
    type: number
    exclusiveMinimum: 0
    description: periodic domain length (1D cases)
  T:
    type: number
    exclusiveMinimum: 0
    description: final time of the uncontrolled forward problem
  a:
    type: number
    description: "Burgers: the constant a of the Cole-Hopf potential a + exp(-pi^2 nu (t - 5)) cos(pi x) (2 in the
      paper's u_an); it must exceed exp(5 pi^2 nu) at the largest nu so that u_an stays exact. Fixed unless
      a_range is set"
  amplitude:
    type: number
    exclusiveMinimum: 0
    description: "Navier-Stokes: the initial amplitude A_0 of the Taylor-Green mode (1 in the paper; the unforced
      solution is A_0 exp(-2 nu t) times the mode). Fixed unless amplitude_range is set"
  speeds:
    type: array
    items: {type: number, exclusiveMinimum: 0}
    minItems: 1
    description: KdV soliton speeds of the initial condition
patternProperties:
  "^b[2-5]$":
    title: b2, b3, b4, b5
    type: number
    description: "Burgers: the amplitude b_k of the further heat mode b_k exp(-k^2 pi^2 nu t) cos(k pi x) of the
      Cole-Hopf potential (0 in the paper); a must exceed exp(5 pi^2 nu) + sum_k max|b_k| so that u stays exact.
      Fixed unless b<k>_range is set (each one more dimension of xi: the M-scaling study)"
  "^[a-z][a-z0-9]*_range$":
    title: <p>_range
    type: array
    items: {type: number}
    minItems: 2
    maxItems: 2
    description: "[low, high] of a case's uncertain parameter p when it is not called nu (the field <p>_range of
      the case's dataclass, e.g. eps_range of allen_cahn, the diffusion coefficient eps of u_t = eps u_xx + u - u^3),
      read per family as nu_range is; a key the case's dataclass lacks is refused, and the lower end must be above
      the case's parameter_lower_bound where it declares one (ParameterLowerBound). A case whose
      dataclass declares uncertain_fields (Burgers: nu, a) takes <p>_range for each of them: every range set is one
      dimension of xi (M = the number set; a field without a range keeps its scalar value <p>)"
  "^[a-z][a-z0-9]*_family$":
    title: <p>_family
    type: string
    enum: [legendre, jacobi, hermite, laguerre, lognormal]
    description: "distribution of a further uncertain parameter p of the case (one more dimension of xi, in the
      order of the case's uncertain_fields after its first parameter), read as family is for nu; only with
      <p>_range set (default legendre)"
  "^[a-z][a-z0-9]*_(jacobi_alpha|jacobi_beta|laguerre_shape)$":
    title: <p>_jacobi_alpha, <p>_jacobi_beta, <p>_laguerre_shape
    type: number
    description: "the shape keys of a further uncertain parameter p, read as jacobi_alpha, jacobi_beta and
      laguerre_shape are for nu (each only with its family: <p>_family: jacobi or laguerre)"
additionalProperties: false
