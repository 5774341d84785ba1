# The example's demonstrations (pass `--config-dir examples/stack_blocks/conf sim=stack_blocks`
# to skillprior-generate): 2 demos per object set (6 in all, the fewest that the execution
# experiment's training needs), the teacher's settings as the default world's.
defaults:
  - default
  - _self_

n_per_set: 2
object_sets: null
