# The former protocol, for comparison and timing: one road realisation, 10 s with a 2 s transient (8 s window).
#   python bench/bench_campaign.py   (times it beside the paper protocol)
extends: paper_table3.yaml
name: paper_table3_r1_10s
roads: 1
test:
  duration: 10.0
analysis:
  transient: 2.0
