# Monte Carlo sensitivity campaign of Shojaeefard, Khalkhali & Yarmohammadisatri, VSD 55:6 (2017), Section 4:
# the eight Table 3 parameters of the front Macpherson corner varied uniformly, the corner model driven by the
# paper's random road (ISO 8608 class C by the Eq 29 shaping filter), five RMS outputs -> PCC (Table 4).
#
#   python -m analysis campaign config/campaigns/paper_table3.yaml -o out/table3 [--n N] [--seed S] [--workers W]
#   python -m analysis all config/campaigns/paper_table3.yaml -o out/table3
#
# Units: SI (N/m, N s/m, kg, m). Parameter names are CornerParams fields (A, B, C = the paper's a, b, c).
name: paper_table3
vehicle: logan                 # config/vehicles/logan.yaml: the non-varied corner values (alpha, theta0, ...)

sampler: lhs                   # lhs (default) | sobol | random -- scipy.stats.qmc, seeded
n: 1000                        # runs (the paper does not state its N; Table 5's noise suggests ~1300)
seed: 20170601                 # design seed (the same seed and n give the same design on every machine)
chunk: 250                     # parameter sets per run_batch call; fixed by sample index (part of the design:
                               # a resumed campaign must use the same chunk)

# The paper's Table 3 (uniform). analysis/paper.py keeps the paper's own copy for comparison only; a test checks
# that the two agree.
parameters:
  ks: {dist: uniform, min: 25000.0, max: 35000.0, unit: N/m}      # strut spring rate
  cs: {dist: uniform, min: 1350.0, max: 5500.0, unit: N s/m}      # strut damping
  ms: {dist: uniform, min: 300.0, max: 350.0, unit: kg}           # corner sprung mass
  mu: {dist: uniform, min: 20.0, max: 25.0, unit: kg}             # unsprung mass
  A: {dist: uniform, min: 0.6, max: 0.7, unit: m}                 # |ow| (paper a)
  B: {dist: uniform, min: 0.27, max: 0.37, unit: m}               # |op| (paper b)
  C: {dist: uniform, min: 0.3, max: 0.4, unit: m}                 # |oq| control-arm length (paper c)
  kt: {dist: uniform, min: 190000.0, max: 230000.0, unit: N/m}    # tyre rate
  # other distributions: {dist: normal, mean, std} | {dist: truncnormal, mean, std, min, max}
  #                      | {dist: loguniform, min, max}

# The test: any TestDescription field (rig_sim.rig.TestSpec). The paper's random road.
test:
  profile: iso_shaping         # paper Eq 29 shaping filter
  road_class: C                # ISO 8608 class C ("average")
  speed: 20.0                  # m/s (72 km/h)
  duration: 10.0               # s, including the transient below
  start_delay: 0.0             # s; the road starts at t = 0 from rest, the transient is discarded instead
  sample_period: 0.001         # s (1 kHz)
  model: corner                # the paper's 2-DOF Macpherson corner (post FL), vectorised by run_batch
  seed: 1                      # road seed: every run sees the same road (only the parameters vary)

analysis:
  transient: 2.0               # s discarded at the start: metrics over [2, 10] s

bag:
  block_size: 1000             # samples per message (1 s at 1 kHz)
  compression: zstd
  topics: [/rig/test, /rig/status, /suspension/sensors, /suspension/state]   # what the metrics need
  start_stamp: 0               # ns, stamp of sample 0 (fixed, so bags are reproducible)
