# Variance-based (Sobol) indices of the paper_table3 campaign's outputs on their own Saltelli design
# (analysis.sobol.sample: N base points -> N (k + 2) runs; N a power of 2). Everything else -- parameters,
# vehicle, test, analysis window, bag layout -- comes from the base campaign (one place for each fact).
#
#   python -m analysis sobol config/campaigns/sobol.yaml -o out/sobol
#   python -m analysis report out/table3 --sobol out/sobol
extends: paper_table3.yaml
name: paper_table3_sobol
sampler: saltelli              # requires uniform parameters (SALib bounds)
n: 128                         # base points -> 128 x (8 + 2) = 1280 runs
seed: 20170602

roads: 1                       # Sobol on one road realisation (1280 runs); the road spread is the paper campaign's
