"""Entry points: every argparse main of rig_sim (the only room of the package that may import ``analysis``)."""
