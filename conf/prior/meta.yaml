# The meta-level prior p(γ_j = 1) = σ(ϕ_jᵀθ) (paper Sec. IV-B), θ fitted by IRLS on earlier
# skills' labelled meta features (in the experiments: the other tasks' skills, ground truth).
kind: meta
ridge: 0.01            # ½·ridge·‖θ‖²: keeps separable labels finite (skillprior.prior.MetaPrior)
training_set: paper    # paper: half of the pool's positives + as many negatives | all: the pool
calibration: none      # none: the paper's | base_rate: King & Zeng's case-control correction
