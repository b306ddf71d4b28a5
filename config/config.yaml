# The paper's configuration (../shared/paper). Every key is explained in config/README.md.
# Edit a value and rerun `snakemake -j2`: only the rules reading that section rerun.
seed: 0
device: auto
cases: [burgers, kdv, ns]

burgers:
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 256, nt: 251}
  pinn: {}
  reference: {}
  decay: {}
  validate: {}
  smpc: {}
  baseline: {}

kdv:
  pde: {nu_range: [0.8, 1.2]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 2}
  grid: {nx: 256, nt: 101}
  pinn: {}
  reference: {}
  decay: {}
  validate: {}
  smpc: {}
  baseline: {}

ns:
  pde: {nu_range: [0.008, 0.012]}
  quadrature: {family: legendre, n_nodes: 5}
  pce: {order: 3}
  grid: {nx: 64, ny: 64, nt: 51}
  pinn: {}
  reference: {}
  decay: {}
  validate: {}
  smpc: {}
  baseline: {}
