# The meta-level prior p(γ_j = 1) = σ(ϕ_jᵀθ) (paper Sec. IV-B), θ fitted by IRLS on earlier
# skills' labelled meta features (in the experiments: the other tasks' skills, ground truth),
# CALIBRATED: what a user learns a new skill with (skillprior-train, the curriculum, the
# learning-core API). The paper's balanced training set has a base rate of ½ where a new
# skill's features are about 9 % relevant, so its logits are moved to the pool's relevant
# fraction (King & Zeng's case-control correction; docs/decisions.md). The paper's protocol:
# prior=meta_paper, or prior.calibration=none.
kind: meta
ridge: 0.01            # ½·ridge·‖θ‖²: keeps separable labels finite (skillprior.prior.MetaPrior)
training_set: paper    # paper: half of the pool's positives + as many negatives | all: the pool
calibration: base_rate # base_rate: King & Zeng's case-control correction | none: the paper's
