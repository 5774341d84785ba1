"""What both Gibbs kernels share: the Pyro ``MCMCKernel`` contract for an SSVS model.

A kernel is built on a model (``Kernel(ssvs_model)``), and ``pyro.infer.MCMC`` passes the model's
arguments to :meth:`setup`. The kernel reads the problem from the model itself, not from argument
names: it traces the model with every latent site fixed (no random number is drawn) and takes the
prior p(γ_j = 1) from the ``gamma`` site's Bernoulli, ŝ² and š² from the ``w`` site's Normal
under γ = 0 and γ = 1, a and b from the ``sigma2`` site's Inverse-Gamma, W̃ from the one observed
site and Φ from that site's mean, which must be Σ_j w_jk φ_ji (linear in w, no offset) with
standard deviation σ_k. A model whose sites are anything else is refused with a message naming
the site (the kernel samples exactly :func:`~skillprior.ssvs.model.ssvs_model`'s family).

Sites in ``params``: ``gamma`` (B, M, 1), ``sigma2`` (B, 1, K1), ``w`` (B, M, K1) where the sweep
samples it, and ``gamma_prob`` (B, M, 1): p(γ_j = 1 | rest) as the sweep computed it, whose
average over the samples is the Rao-Blackwellised inclusion probability.

Initial values: by default every γ_j = 1 and σ² = ``init_sigma2`` (the paper's), w = 0. Values
given through ``MCMC(..., initial_params={...})`` or by assigning ``kernel.initial_params``
replace them (any subset of the kernel's sites, each of the site's full shape, validated), and
are used by every later :meth:`setup` until replaced (as Pyro's HMC does); assign None to return
to the defaults. (The paper's sweep draws w | γ, σ² first, so a given w does not change its
chain; the collapsed sweep with ``sample_weights=True`` likewise redraws w before using it.)

Centred data (every row of Φ and column of W̃ summing to zero, as ``select_features`` makes
them): the sweeps run on Φ and W̃ projected onto the N − 1 directions orthogonal to the constant
one (:func:`centred_basis`), where all of the data lies. Every conditional is unchanged (along the
constant direction both the targets and Φᵀ w are zero, so it only adds a γ- and w-free factor
(2πσ_k²)^(−1/2)), and σ²'s shape keeps all N demos; the N×N algebra shrinks to (N − 1)².

Degrees of freedom: both sweeps give σ_k² the conditional Inv-Gamma(a + N/2, ·) of the model as
written (all N demos count, also after centring); :mod:`skillprior.ssvs.exact` says why and
``exact_sigma2_mean`` is the reference both are tested against.

Random numbers: each sweep draws one key from ``generator`` (a ``torch.Generator``) or, when it is
None, from torch's global generator, which ``pyro.set_rng_seed`` and Pyro's multi-process chains
seed; the compiled sweep derives every problem's stream from that key. Pyro's multi-process
chains each run a copy of the kernel, so a ``generator`` would be copied into every worker in the
same state: a copy that finds itself in another process than the one that built it derives its
own generator from one draw of ``generator`` and the process's global seed, which Pyro sets to
base seed + chain id in each worker. The chains then differ and are reproducible (given the
generator's seed and the global seed); in the process that built the kernel, ``generator`` alone
decides every draw.
"""

from __future__ import annotations

import inspect
import itertools
import math
import os
from dataclasses import dataclass

import numpy as np
import torch
import torch.distributions as tdist
from pyro import poutine
from pyro.infer.mcmc.mcmc_kernel import MCMCKernel
from pyro.poutine.messenger import Messenger
from pyro.poutine.subsample_messenger import _Subsample

from skillprior.ssvs.model import Hyperparameters, ssvs_model

LATENT_SITES = ("gamma", "w", "sigma2")


@dataclass(frozen=True)
class SweepSums:
    """What :meth:`SSVSGibbsKernel.run_sweeps` returns: gamma_sum and prob_sum (B, M), the sums
    of γ and of p(γ_j = 1 | ·) over the ``num_samples`` kept sweeps; state, the sites after the
    last sweep (as in ``params``: gamma (B, M, 1), sigma2 (B, 1, K1), gamma_prob, w)."""

    gamma_sum: torch.Tensor
    prob_sum: torch.Tensor
    state: dict
    num_samples: int


PROGRESS_CALLS = 50
"""Compiled calls a run with a progress callback is split into (one per 2 % of the sweeps)."""


class SSVSGibbsKernel(MCMCKernel):
    """Base class: reads the problem from the model and holds the sampler state between sweeps."""

    #: sites this kernel puts into ``params`` besides gamma, gamma_prob and sigma2
    samples_weights: bool = True

    def __init__(self, model=ssvs_model, *, generator: torch.Generator | None = None,
                 init_sigma2: float = 1.0):
        if not callable(model):
            raise ValueError(f"model must be callable (e.g. ssvs_model), got {model!r}")
        if generator is not None and not isinstance(generator, torch.Generator):
            raise ValueError(f"generator must be a torch.Generator or None, got "
                             f"{type(generator).__name__}")
        if (isinstance(init_sigma2, bool) or not isinstance(init_sigma2, int | float | np.number)
                or not math.isfinite(init_sigma2) or not init_sigma2 > 0):
            raise ValueError(f"init_sigma2 must be a positive finite number, got {init_sigma2!r}")
        self.model = model
        self.generator = generator
        self.init_sigma2 = float(init_sigma2)
        self.transforms = {}  # all sites are sampled in their own (constrained) space
        self._given_initial_params = None
        self._initial_params = None
        self._rng = generator
        self._owner_pid = os.getpid()
        self._flips = 0.0
        self._sweeps = 0

    # --- pickling (Pyro's "spawn" chains send the kernel to each worker) --------------------
    def __getstate__(self):
        # A torch.Generator travels as plain bytes: torch.multiprocessing's default
        # file-descriptor sharing fails on a generator's state tensor in a spawned worker.
        state = self.__dict__.copy()
        state.pop("_rng", None)
        if isinstance(self.generator, torch.Generator):
            state["generator"] = ("torch.Generator", str(self.generator.device),
                                  bytes(self.generator.get_state().numpy().tobytes()))
        return state

    def __setstate__(self, state):
        gen = state.get("generator")
        if isinstance(gen, tuple) and gen and gen[0] == "torch.Generator":
            restored = torch.Generator(device=gen[1])
            restored.set_state(torch.frombuffer(bytearray(gen[2]), dtype=torch.uint8))
            state["generator"] = restored
        self.__dict__.update(state)
        self._rng = self.generator

    # --- MCMCKernel contract -------------------------------------------------------------
    def setup(self, warmup_steps, *args, **kwargs):
        self.setup_problem(read_model(self.model, args, kwargs, self.init_sigma2))

    def setup_problem(self, problem: SSVSProblem) -> None:
        """:meth:`setup` for a problem already read (``read_model`` or :func:`ssvs_problem`)."""
        self.hyper = problem.hyper
        self.shape = problem.shape
        n_problems, n_features, _, n_shape = self.shape
        phi, y = problem.phi, problem.w_target.transpose(-1, -2)  # (B, M, N), (B, K1, N)
        n_demos = phi.shape[-1]
        self._a_post = float(self.hyper.a) + 0.5 * n_demos  # σ²'s conditional shape: all N
        if n_demos >= 2 and _centred(phi) and _centred(y):
            basis = centred_basis(n_demos)  # the constant direction carries nothing
            phi, y = phi @ basis, y @ basis
        self._phi = phi.contiguous().numpy()  # (B, M, N') and (B, K1, N'), N' = N or N − 1
        self._y = y.contiguous().numpy()
        prior = problem.prior
        self._logit_prior = (prior.log() - (-prior).log1p()).contiguous().numpy()
        # Paper: every γ_j starts at 1, σ² at a predefined value.
        init = {
            "gamma": torch.ones(n_problems, n_features, 1, dtype=torch.float64),
            "sigma2": torch.full((n_problems, 1, n_shape), self.init_sigma2, dtype=torch.float64),
        }
        if self.samples_weights:
            init["w"] = torch.zeros(n_problems, n_features, n_shape, dtype=torch.float64)
        init["gamma_prob"] = prior.unsqueeze(-1).clone()
        if self._given_initial_params is not None:
            init.update(self._check_initial_params(self._given_initial_params, init))
        self._initial_params = init
        self._rng = self._run_generator()
        self._flips, self._sweeps = 0.0, 0

    @property
    def initial_params(self):
        if self._initial_params is None:  # before setup: what was given, if anything
            return None if self._given_initial_params is None else dict(
                self._given_initial_params)
        return {k: v.clone() for k, v in self._initial_params.items()}

    @initial_params.setter
    def initial_params(self, params):
        if params is None:
            self._given_initial_params = None
            return
        if not isinstance(params, dict):
            raise ValueError(f"initial_params must be a dict of site name → tensor, got "
                             f"{type(params).__name__}")
        self._given_initial_params = dict(params)

    def sample(self, params):
        state = {k: v.detach().to(torch.float64).contiguous().clone() for k, v in
                 params.items()}
        n_problems, n_features = self.shape[:2]
        unused = np.empty((n_problems, n_features))  # no sums: the one sweep is "warm-up"
        keys = np.array([self._sweep_key()], dtype=np.int64)
        flips = self._run(state, keys, 1, unused, unused)
        self._flips += float(flips.sum()) / (n_problems * n_features)
        self._sweeps += 1
        return state

    def run_sweeps(self, warmup_steps: int, num_samples: int, *args, **kwargs) -> SweepSums:
        """One chain of ``MCMC(self, num_samples=..., warmup_steps=...).run(*args, **kwargs)``
        in one compiled call: the same sweeps with the same random numbers (the same keys from
        the same generator), so the same draws, but instead of the samples their sums over the
        ``num_samples`` sweeps after the warm-up (and the final state). No per-sweep Python.
        """
        _check_counts(warmup_steps, num_samples)
        return self.run_problem_sweeps(read_model(self.model, args, kwargs, self.init_sigma2),
                                       warmup_steps, num_samples)

    def run_problem_sweeps(self, problem: SSVSProblem, warmup_steps: int,
                           num_samples: int, progress=None) -> SweepSums:
        """:meth:`run_sweeps` for a problem already read (``read_model`` or
        :func:`ssvs_problem`). ``progress``: None, or called with the number of sweeps just
        done after each of up to :data:`PROGRESS_CALLS` compiled calls (e.g. a tqdm bar's
        ``update``); the calls use the same keys in turn, so the draws are those of one call."""
        _check_counts(warmup_steps, num_samples)
        self.setup_problem(problem)
        state = {k: v.contiguous() for k, v in self.initial_params.items()}
        n_problems, n_features = self.shape[:2]
        warmup, n_sweeps = int(warmup_steps), int(warmup_steps) + int(num_samples)
        keys = torch.randint(0, 2**63 - 1, (n_sweeps,), generator=self._rng).numpy()
        gamma_sum = np.zeros((n_problems, n_features))
        prob_sum = np.zeros((n_problems, n_features))
        calls = 1 if progress is None else min(PROGRESS_CALLS, n_sweeps)
        ends = np.linspace(0, n_sweeps, calls + 1).round().astype(int)
        flips = np.zeros(n_problems, dtype=np.int64)
        for start, end in itertools.pairwise(ends.tolist()):
            flips += self._run(state, keys[start:end], min(max(warmup - start, 0), end - start),
                               gamma_sum, prob_sum)
            if progress is not None:
                progress(int(end - start))
        self._flips += float(flips.sum()) / (n_problems * n_features)
        self._sweeps += n_sweeps
        return SweepSums(torch.from_numpy(gamma_sum), torch.from_numpy(prob_sum), state,
                         int(num_samples))

    def logging(self):
        n_features = self.shape[1] if hasattr(self, "shape") else 0
        return {"flips/sweep": f"{self._flips / max(self._sweeps, 1) * n_features:.2f}"}

    def diagnostics(self):
        return {"flip_rate": self._flips / max(self._sweeps, 1), "sweeps": self._sweeps}

    # --- helpers for subclasses ------------------------------------------------------------
    def _run(self, state: dict, keys: np.ndarray, n_warmup: int, gamma_sum: np.ndarray,
             prob_sum: np.ndarray) -> np.ndarray:
        """len(keys) sweeps from ``state`` (updated in place): sums of γ and p(γ_j = 1 | ·)
        (B, M) over the sweeps s >= n_warmup added to gamma_sum and prob_sum; returns the number
        of γ_j flips (B,) int64."""
        raise NotImplementedError

    def _sweep_key(self) -> int:
        """One 63-bit key per sweep; the compiled sweep derives every problem's stream from it."""
        return int(torch.randint(0, 2**63 - 1, (1,), generator=self._rng))

    def _run_generator(self):
        """The generator this run draws from (see the module docstring)."""
        if self.generator is None or os.getpid() == self._owner_pid:
            return self.generator
        draw = int(torch.randint(0, 2**63 - 1, (1,), generator=self.generator))
        seed = np.random.SeedSequence([draw, torch.initial_seed()]).generate_state(1, np.uint64)
        return torch.Generator().manual_seed(int(seed[0] >> np.uint64(1)))

    def _check_initial_params(self, given: dict, defaults: dict) -> dict:
        """Validate user-given initial values against the kernel's sites; float64 copies."""
        unknown = sorted(set(given) - set(defaults))
        if unknown:
            raise ValueError(
                f"initial_params has unknown site(s) {unknown}; this kernel samples "
                f"{sorted(defaults)}" + ("" if self.samples_weights else
                                         " (w is integrated out: sample_weights=False)"))
        out = {}
        for name, value in given.items():
            try:
                t = torch.as_tensor(value).detach().to("cpu", torch.float64).clone()
            except (TypeError, ValueError, RuntimeError) as err:
                raise ValueError(f"initial_params[{name!r}] must be a numeric tensor, got "
                                 f"{type(value).__name__}") from err
            want = tuple(defaults[name].shape)
            if tuple(t.shape) != want:
                raise ValueError(f"initial_params[{name!r}] has shape {tuple(t.shape)}; the "
                                 f"model's site has shape {want} (with num_chains > 1, MCMC "
                                 "takes a leading chain dimension on top)")
            if not bool(torch.isfinite(t).all()):
                raise ValueError(f"initial_params[{name!r}] contains NaN or inf")
            if name == "gamma" and not bool(((t == 0) | (t == 1)).all()):
                raise ValueError("initial_params['gamma'] must be 0 or 1 everywhere")
            if name == "sigma2" and not bool((t > 0).all()):
                raise ValueError("initial_params['sigma2'] must be positive everywhere")
            if name == "gamma_prob" and not bool(((t >= 0) & (t <= 1)).all()):
                raise ValueError("initial_params['gamma_prob'] must lie in [0, 1]")
            out[name] = t
        return out


def centred_basis(n: int) -> torch.Tensor:
    """(n, n − 1) orthonormal basis of the vectors that sum to zero (Helmert's)."""
    basis = torch.zeros(n, n - 1, dtype=torch.float64)
    for k in range(1, n):
        basis[:k, k - 1] = 1.0 / math.sqrt(k * (k + 1))
        basis[k, k - 1] = -k / math.sqrt(k * (k + 1))
    return basis


def _centred(x: torch.Tensor) -> bool:
    """Every row of x (..., N) sums to zero up to round-off."""
    return bool((x.sum(-1).abs() <= 1e-12 * x.abs().sum(-1)).all())


def _check_counts(warmup_steps, num_samples):
    for name, value, low in (("warmup_steps", warmup_steps, 0), ("num_samples", num_samples, 1)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < low:
            raise ValueError(f"{name} must be an integer >= {low}, got {value!r}")


# --- reading the problem from the model ------------------------------------------------------
class SSVSProblem:
    """What the kernel reads from a model: phi (B, M, N), w_target (B, N, K1), prior (B, M)
    (float64), the hyperparameters, shape = (B, M, N, K1) and the observed site's name."""

    def __init__(self, phi, w_target, prior, hyper, obs_name):
        self.phi, self.w_target, self.prior, self.hyper = phi, w_target, prior, hyper
        self.obs_name = obs_name
        self.shape = (*phi.shape, w_target.shape[-1])


class _FixLatents(Messenger):
    """Gives every latent sample site the value ``make(name, fn)``: no random number is drawn."""

    def __init__(self, make):
        super().__init__()
        self.make = make

    def _pyro_sample(self, msg):
        if msg["is_observed"] or isinstance(msg["fn"], _Subsample):  # plates are sites too
            return
        msg["value"] = self.make(msg["name"], msg["fn"])
        msg["is_observed"] = True
        msg["infer"] = {**msg["infer"], "_fixed_latent": True}


def _trace(model, args, kwargs, make):
    try:
        tr = poutine.trace(_FixLatents(make)(model)).get_trace(*args, **kwargs)
    except ZeroDivisionError as err:  # pyro.plate of size 0
        raise ValueError("the model has an empty plate (B = 0 problems, or no features, demos "
                         "or shape parameters); every dimension must be at least 1") from err
    return {name: node for name, node in tr.nodes.items()
            if node["type"] == "sample" and not isinstance(node["fn"], _Subsample)}


def _check_arguments(model, args, kwargs):
    """Every array argument of the model is finite and non-empty (ValueError naming it)."""
    try:
        bound = inspect.signature(model).bind(*args, **kwargs).arguments
    except (TypeError, ValueError):
        bound = {**{f"#{i}": v for i, v in enumerate(args)}, **kwargs}
    for name, value in bound.items():
        if isinstance(value, np.ndarray) and value.dtype.kind in "biuf":
            value = torch.from_numpy(np.asarray(value, dtype=np.float64))
        if not isinstance(value, torch.Tensor):
            continue
        if value.numel() == 0:
            raise ValueError(f"model argument {name!r} is empty (shape {tuple(value.shape)}): "
                             "B = 0 problems, or no features, demos or shape parameters")
        if (value.is_floating_point() or value.is_complex()) and not bool(
                torch.isfinite(value).all()):
            raise ValueError(f"model argument {name!r} contains NaN or inf")


def _exact(t, rel, what, ref):
    """Require t == ref to round-off (relative to the dtype's precision)."""
    t, ref = torch.as_tensor(t, dtype=torch.float64), torch.as_tensor(ref, dtype=torch.float64)
    tol = rel * (1.0 + float(ref.abs().max()) if ref.numel() else 1.0)
    if t.shape != ref.shape or not bool(((t - ref).abs() <= tol).all()):
        raise ValueError(what)


def read_model(model, args, kwargs, init_sigma2: float = 1.0) -> SSVSProblem:
    """Trace ``model(*args, **kwargs)`` and read the SSVS problem off its sites.

    Refuses (ValueError naming the site) a model outside the kernel's family: latent sites
    gamma ~ Bernoulli(p) (B, M, 1), w ~ Normal(0, ŝ or š by γ) (B, M, K1), sigma2 ~
    Inv-Gamma(a, b) (B, 1, K1) with scalar a, b, and one observed Normal site (B, N, K1) with mean
    Σ_j w_jk φ_ji and standard deviation σ_k. Every tensor read must be finite.
    """
    _check_arguments(model, args, kwargs)

    def maker(gamma_value, w_value, sigma2_value):
        def make(name, fn):
            shape = tuple(fn.batch_shape) + tuple(fn.event_shape)
            if name not in LATENT_SITES:  # reported after the trace, once all sites are known
                return torch.zeros(shape, dtype=fn.mean.dtype)
            value = {"gamma": gamma_value, "w": w_value, "sigma2": sigma2_value}[name]
            value = value(shape) if callable(value) else value
            dtype = fn.mean.dtype if fn.mean.is_floating_point() else torch.get_default_dtype()
            return torch.as_tensor(value).to(dtype).expand(shape) if value.dim() == 0 else \
                torch.as_tensor(value).to(dtype)
        return make

    def ones(s):
        return torch.ones(s, dtype=torch.float64)

    def zeros(s):
        return torch.zeros(s, dtype=torch.float64)

    leaf = {}

    def zero_leaf(s):  # w = 0, tracked: Φ is the gradient of the observation's mean in w
        leaf["w"] = torch.zeros(s, dtype=torch.float64, requires_grad=True)
        return leaf["w"]

    with torch.enable_grad():
        first = _trace(model, args, kwargs, maker(
            ones, zero_leaf, lambda s: torch.full(s, init_sigma2, dtype=torch.float64)))
    for name in LATENT_SITES:
        if name not in first:
            raise ValueError(f"model has no sample site {name!r}; use ssvs_model or a model "
                             "with the same sites (gamma, w, sigma2 and one observed site)")
    observed = [n for n, node in first.items() if node["is_observed"] and n not in LATENT_SITES
                and not node["infer"].get("_fixed_latent")]
    extra = [n for n in first if n not in LATENT_SITES and n not in observed]
    if extra:
        raise ValueError(f"model has latent sample site(s) {extra} the kernel does not sample; "
                         f"its latent sites must be exactly {list(LATENT_SITES)}")
    if len(observed) != 1:
        raise ValueError(f"model must have exactly one observed sample site (the targets W̃), "
                         f"got {observed}")
    obs_name = observed[0]

    def site_dist(nodes, name, cls, cls_name):
        fn = nodes[name]["fn"]
        if not isinstance(fn, cls):
            raise ValueError(f"model site {name!r} must be a {cls_name} distribution (the kernel "
                             f"implements no other), got {type(fn).__name__}")
        if tuple(fn.event_shape) != ():
            raise ValueError(f"model site {name!r} must have no event dims (use plates, not "
                             f".to_event), got event shape {tuple(fn.event_shape)}")
        return fn

    g_fn = site_dist(first, "gamma", tdist.Bernoulli, "Bernoulli")
    w_fn = site_dist(first, "w", tdist.Normal, "Normal")
    s_fn = site_dist(first, "sigma2", tdist.InverseGamma, "InverseGamma")
    o_fn = site_dist(first, obs_name, tdist.Normal, "Normal")
    g_shape, w_shape, s_shape = (tuple(f.batch_shape) for f in (g_fn, w_fn, s_fn))
    w_target = torch.as_tensor(first[obs_name]["value"]).detach().to("cpu", torch.float64)
    if len(g_shape) != 3 or g_shape[-1] != 1:
        raise ValueError(f"model site 'gamma' must have shape (B, M, 1), got {g_shape}")
    n_problems, n_features, _ = g_shape
    if w_target.dim() != 3:
        raise ValueError(f"observed site {obs_name!r} must have shape (B, N, K1), got "
                         f"{tuple(w_target.shape)}")
    n_demos, n_shape = w_target.shape[1:]
    want = {"w": (n_problems, n_features, n_shape), "sigma2": (n_problems, 1, n_shape),
            obs_name: (n_problems, n_demos, n_shape)}
    for name, shape in zip(("w", "sigma2", obs_name), (w_shape, s_shape,
                                                        tuple(o_fn.batch_shape)), strict=True):
        if shape != want[name] or w_target.shape[0] != n_problems:
            raise ValueError(f"model site {name!r} has shape {shape}, the kernel expects "
                             f"{want[name]} (gamma {g_shape}, {obs_name} "
                             f"{tuple(w_target.shape)})")
    if min(n_problems, n_features, n_demos, n_shape) < 1:
        raise ValueError(f"empty problem: B, M, N, K1 = {n_problems}, {n_features}, {n_demos}, "
                         f"{n_shape}; each must be at least 1")
    if not bool(torch.isfinite(w_target).all()):
        raise ValueError(f"the observed targets (site {obs_name!r}) contain NaN or inf")

    prior = g_fn.probs.detach().to("cpu", torch.float64)[..., 0]
    if not bool(torch.isfinite(prior).all()) or not bool(((prior > 0) & (prior < 1)).all()):
        raise ValueError("the prior (the probs of site 'gamma') must lie strictly inside (0, 1) "
                         "and be finite")
    conc = s_fn.concentration.detach().to(torch.float64)
    rate = s_fn.rate.detach().to(torch.float64)
    if conc.numel() == 0 or not (bool((conc == conc.flatten()[0]).all())
                                 and bool((rate == rate.flatten()[0]).all())):
        raise ValueError("model site 'sigma2' must be Inv-Gamma(a, b) with the same a and b "
                         "for every problem and shape parameter")
    a_shape, b_rate = float(conc.flatten()[0]), float(rate.flatten()[0])

    def constant_scale(fn, what):
        loc = fn.loc.detach().to(torch.float64)
        scale = fn.scale.detach().to(torch.float64)
        if not bool((loc == 0).all()):
            raise ValueError("model site 'w' must have mean 0")
        if not bool(torch.isfinite(scale).all()) or not bool((scale == scale.flatten()[0]).all()):
            raise ValueError(f"model site 'w' must have one standard deviation for every weight "
                             f"with {what}")
        return float(scale.flatten()[0])

    slab_sd = constant_scale(w_fn, "γ = 1")
    second = _trace(model, args, kwargs, maker(zeros, zeros, ones))
    spike_sd = constant_scale(second["w"]["fn"], "γ = 0")
    if not (spike_sd > 0 and slab_sd > spike_sd):
        raise ValueError(f"model site 'w' must be broader under γ = 1 than under γ = 0 "
                         f"(standard deviations {slab_sd!r} and {spike_sd!r})")
    try:
        hyper = Hyperparameters(spike_sd, (slab_sd / spike_sd) ** 2, a_shape, b_rate)
    except ValueError as err:
        raise ValueError(f"the model's hyperparameters are out of range: {err}") from err
    loc0 = o_fn.loc.detach().to(torch.float64)
    if not bool(torch.isfinite(loc0).all()) or not bool((loc0 == 0).all()):
        raise ValueError(f"the mean of observed site {obs_name!r} must be Σ_j w_jk φ_ji with no "
                         "offset (it is not zero at w = 0)")

    # Φ from the observation's mean μ_nk = Σ_j w_jk φ_jn: ∂(Σ_k μ_{n_k,k}) / ∂w_jk = φ_{j,n_k},
    # so one backward pass reads K1 demos' columns of Φ for every feature.
    phi = torch.empty(n_problems, n_features, n_demos, dtype=torch.float64)
    if "w" not in leaf or not o_fn.loc.requires_grad:
        raise ValueError(f"the mean of observed site {obs_name!r} must be Σ_j w_jk φ_ji, a "
                         "differentiable torch function of site 'w'")
    for start in range(0, n_demos, n_shape):
        cols = list(range(start, min(start + n_shape, n_demos)))
        cotangent = torch.zeros(o_fn.loc.shape, dtype=o_fn.loc.dtype)
        for k, n in enumerate(cols):
            cotangent[:, n, k] = 1.0
        (grad,) = torch.autograd.grad(o_fn.loc, leaf["w"], cotangent, retain_graph=True,
                                      allow_unused=True)
        if grad is None:
            grad = torch.zeros_like(leaf["w"])
        phi[:, :, cols] = grad.detach().to(torch.float64)[:, :, :len(cols)]
    del leaf["w"], first
    if not bool(torch.isfinite(phi).all()):
        raise ValueError(f"the features Φ (read from the mean of observed site {obs_name!r}) "
                         "contain NaN or inf")

    # One check at random latent values: the sites are what the kernel assumes, everywhere.
    gen = torch.Generator().manual_seed(0)
    g_r = torch.randint(0, 2, (n_problems, n_features, 1), generator=gen).double()
    w_r = torch.randn(n_problems, n_features, n_shape, generator=gen, dtype=torch.float64)
    s_r = 0.5 + torch.rand(n_problems, 1, n_shape, generator=gen, dtype=torch.float64)
    check = _trace(model, args, kwargs, maker(g_r, w_r, s_r))
    o_r = check[obs_name]["fn"]
    rel = 100 * torch.finfo(o_r.loc.dtype).eps
    _exact(check["w"]["fn"].scale, rel,
           "model site 'w' must have standard deviation š where γ_j = 1 and ŝ where γ_j = 0 "
           "(the same for every weight of feature j)",
           torch.where(g_r > 0.5, torch.tensor(slab_sd, dtype=torch.float64),
                       torch.tensor(spike_sd, dtype=torch.float64)).expand(w_shape))
    _exact(o_r.loc, rel * max(1.0, float(phi.abs().max())) * n_features,
           f"the mean of observed site {obs_name!r} must be Σ_j w_jk φ_ji (linear in w)",
           torch.einsum("bmn,bmk->bnk", phi, w_r))
    _exact(o_r.scale, rel, f"observed site {obs_name!r} must have standard deviation σ_k "
           "(the square root of site 'sigma2')", s_r.sqrt().expand(want[obs_name]))
    _exact(check["gamma"]["fn"].probs[..., 0], rel, "the prior (site 'gamma') must not depend "
           "on the other latent sites", prior)
    return SSVSProblem(phi, w_target, prior, hyper, obs_name)


def ssvs_problem(phi, w_target, prior, hyper: Hyperparameters) -> SSVSProblem:
    """What :func:`read_model` reads from ``ssvs_model(phi, w_target, prior, *hyper)``, without
    tracing it: phi (B, M, N), w_target (B, N, K1), prior (B, M) float64 tensors, checked by the
    caller. The hyperparameters go through the same float64 steps as the model's sites (ŝ and š
    as standard deviations, then back), so a kernel set up either way draws the same chain."""
    shape = (*phi.shape, w_target.shape[-1])
    if len(shape) != 4 or min(shape) < 1:
        raise ValueError(f"empty problem: B, M, N, K1 = {', '.join(map(str, shape))}; each must be "
                         "at least 1")
    spike, slab = hyper.spike_var, hyper.slab_var
    spike_sd = math.sqrt(spike + (slab - spike) * 0.0)  # the w site's scale under γ = 0 ...
    slab_sd = math.sqrt(spike + (slab - spike) * 1.0)  # ... and under γ = 1
    read = Hyperparameters(spike_sd, (slab_sd / spike_sd) ** 2, float(hyper.a), float(hyper.b))
    return SSVSProblem(phi, w_target, prior, read, "w_target")
