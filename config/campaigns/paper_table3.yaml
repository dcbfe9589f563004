# Monte Carlo sensitivity campaign of Shojaeefard, Khalkhali & Yarmohammadisatri, VSD 55:6 (2017), Section 4:
# the eight Table 3 parameters of the front Macpherson corner varied uniformly, the corner model driven by the
# paper's random road (ISO 8608 class C by the Eq 29 shaping filter) at the tyre, five RMS outputs -> PCC (Table 4);
# the paper protocol: 3 s transient discarded, 30 s window, R = 5 road realisations with the same design.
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

# The test: any TestDescription field (rig_sim.rig.TestSpec). The paper's random road, at the tyre.
test:
  profile: iso_shaping         # paper Eq 29 shaping filter
  road_class: C                # ISO 8608 class C ("average")
  speed: 20.0                  # m/s (72 km/h)
  duration: 33.0               # s: the 3 s transient below + a 30 s analysis window
  start_delay: 0.0             # s; the road starts at t = 0 from rest, the transient is discarded instead
  sample_period: 0.001         # s (1 kHz)
  model: corner                # the paper's 2-DOF Macpherson corner (post FL), vectorised by run_batch
  seed: 1                      # road seed of road realisation 1; road r uses seed + r - 1
  actuator: ideal              # ideal: the road at the tyre, as in the paper's model (servo: the rig's 30 Hz
                               # post servo between road and tyre -- see paper_table3_servo.yaml)
  parameters:
    acceleration_limit: 10000.0  # m/s^2. The paper's road is not differentiable (white velocity): its finite-
                                 # difference acceleration at 1 kHz peaks near 1.2e3 m/s^2, far above a real post's
                                 # 200 m/s^2 default; an ideal post stands for the road itself, so the limit is lifted
    velocity_limit: 10.0         # m/s: likewise; the road's finite-difference velocity peaks at 1.94 m/s on road 4,
                                 # next to the 2 m/s default

roads: 5                       # R independent road realisations (seeds 1..5), the same design on each

analysis:
  transient: 3.0               # s discarded at the start: metrics over [3, 33] s (30 s window)
  channels:                    # metric channel -> topic:field (the paper's five outputs; corner FL)
    acc_zs: /suspension/sensors:acc_strut_fl
    theta_ddot: /suspension/state:fl.theta_ddot
    theta: /suspension/state:fl.theta
    d: /suspension/state:fl.d
    v: /suspension/state:fl.v

bag:
  record: metrics              # metrics: only the channels above carry samples (no corner copies); full: every
                               # field of the topics below
  keep_bags: 10                # bags of samples 0..9 kept on every road (50 bags, ~60 MB) for inspection; the
                               # others are written, read back for their metrics, then deleted ('all' keeps all)
  block_size: 33001            # samples per message: the whole run in one message per topic (per-message encode and
                               # decode dominate lean bags: write + read 2-3x faster than 1000-sample blocks)
  compression: none            # zstd gains nothing on these float64 channels (measured 492 MB -> 492 MB per 1000 x
                               # 10 s runs) and costs a third of the write time; 'zstd' works too
  topics: [/rig/test, /rig/status, /suspension/sensors, /suspension/state]   # record: full
  start_stamp: 0               # ns, stamp of sample 0 (fixed, so bags are reproducible)
