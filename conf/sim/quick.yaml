# A smaller world for a first try: 2 demos per object set (6 per task, the fewest that the
# experiments' N = 5 training demos plus one held out need); generates in about 40 % of the time.
defaults:
  - default
  - _self_

n_per_set: 2
