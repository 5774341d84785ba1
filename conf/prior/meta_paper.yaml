# The paper's meta-level prior (Sec. IV-B), as the paper-reproduction experiments' "meta" row:
# θ fitted by IRLS on a balanced training set (half of the pool's positives and as many
# negatives), not calibrated. Its base rate (½) is not a new skill's; conf/prior/meta.yaml is
# the calibrated prior users get by default (docs/decisions.md).
kind: meta
ridge: 0.01            # ½·ridge·‖θ‖²: keeps separable labels finite (skillprior.prior.MetaPrior)
training_set: paper    # paper: half of the pool's positives + as many negatives | all: the pool
calibration: none      # none: the paper's | base_rate: King & Zeng's case-control correction
