# The simulated world's demonstrations (skillprior.apps.generate): the paper's 15 per task, 5 per
# object set, recorded by the teacher at 30 Hz with the head Kinect's fused clouds, and seen by
# the head Kinect during each demo (noise, segmentation, single-view models, tracked poses).
#   python -m skillprior.apps.generate task=all sim=quick        # a smaller world, for a first try
n_per_set: 5       # demos per object set (3 sets per task: 15 demos)
object_sets: null  # e.g. [0] to generate only the first set; null: all three
demonstrator:      # skillprior.sim.teach.demonstrator.DemonstratorConfig (any of its fields)
  rate_hz: 30.0
  torso_lift: 0.15
  duration_jitter: 0.08  # each segment's duration × U(1 − j, 1 + j)
  pace_spread: 0.15      # every segment of a skill × one U(1 − p, 1 + p): the demo's pace
  wobble_sd: 0.0015
  max_attempts: 30
  perceive: true         # the head Kinect during the demo (skillprior.perception.head_kinect)
  kinect_hz: 1.0         # its frame rate, plus every skill segment's first and last sample
