"""CGPANN (the paper's method) and random search over CGPANN genotypes: one configuration, two methods.

A run is fixed by its :class:`CGPANNConfig` and its seed. Fitness is the number of
decisions balanced from the run's start state, capped at ``goal``. The run ends at
the first genotype whose fitness reaches the goal, or when ``max_evals`` genotype
evaluations have been counted (then it is a failure). Evaluations are counted as
the paper counts them: every genotype asked for, the initial ones included, in the
order asked, up to and including the one that reached the goal. An offspring whose
active network equals its parent's has the parent's fitness when the start state is
fixed, so it is not simulated (``evaluations_performed`` counts the simulations).

Under the task's damping fitness (``--task gruau``) fitness is the damping score of one
1,000-decision episode from the start, each new best genotype is put through the success
test, and the run ends at the first that passes (counting rules: :mod:`cgpann.methods.base`).

``method="cgpann"`` is the (1 + 4)-ES (:class:`cgpann.es.OnePlusLambda`);
``method="random-search"`` draws fresh random genotypes until one succeeds
(:class:`cgpann.es.RandomSearch`).

:func:`run_cgpann` runs the whole search in compiled code (:mod:`cgpann.loop`),
returning to Python every chunk of about 0.25 s for progress and Ctrl-C.
:func:`run_cgpann_reference` is the same algorithm in the Python loop
(:func:`cgpann.methods.base.search`); fed the same random draws it makes exactly the
same run (tests/test_loop.py), so it is the compiled loop's readable reference.

``tune_weights="cma"`` makes the run the Lamarckian hybrid of :mod:`cgpann.tuning` (CMA-ES
tunes the parent's active weights at chosen moments; every tuning evaluation counted as above).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from cgpann.compat import CGPANN_CONFIG_KEYS, check_draw, python_loop_genome
from cgpann.es import OnePlusLambda, RandomSearch
from cgpann.functions import FUNCTION_NAMES
from cgpann.genome import Genome, GenomeSpec
from cgpann.methods.base import MethodConfig, ProgressFn, RunResult, run_compiled, run_python
from cgpann.mutation import SIGMA_KEY, Mutation, random_limited, rate_floor
from cgpann.tuning import TUNE_METHODS, TunedES, Tuning

CGP_OPTIONS = (
    "rows",
    "cols",
    "arity",
    "outputs",
    "levels_back",
    "functions",
    "recurrence",
    "output_feedback",
    "weight_range",
)
OPERATOR_OPTIONS = (
    "weight_sigma",
    "sigma_adaptation",
    "rate_adaptation",
    "rate_window",
    "cols_start",
    "grow_after",
    "tune_weights",
    "tune_when",
    "tune_evals",
    "tune_sigma",
)  # issue 26's mutation operators (cgpann.mutation) and the CMA-ES weight tuning (cgpann.tuning)
TUNE_OPTIONS = ("tune_when", "tune_evals", "tune_sigma")  # options of the weight tuning (tune_weights)


@dataclass(frozen=True)
class CGPANNConfig(MethodConfig):
    """Everything that, with a seed, fixes a CGPANN (or random-search) run."""

    rows: int = 15
    cols: int = 15
    arity: int = 6
    outputs: int = 4
    levels_back: int | None = None
    functions: tuple[str, ...] = FUNCTION_NAMES  # the node function set (names of cgpann.functions.FUNCTION_NAMES)
    mutation_rate: float = 0.1
    mutation_mode: str = "count"
    offspring: int = 4
    initial: int = 5
    skip_identical: bool = True
    method: str = "cgpann"  # or "random-search": fresh random genotypes until one succeeds
    # Mutation operators of issue 26 (cgpann.mutation; mutation_mode "single" is single active mutation).
    # In as_dict() only when not at their default (today's uniform weight draw), so every earlier file reads the same.
    weight_sigma: float | None = None  # a mutated weight becomes clip(w + N(0, sigma), -1, 1); None: drawn afresh
    sigma_adaptation: str = "none"  # "lognormal": sigma self-adapted per genotype, starting at weight_sigma
    rate_adaptation: str = "none"  # "one-fifth": the mutation rate adapted by the 1/5 success rule
    rate_window: int = 10  # generations per 1/5-rule step
    cols_start: int | None = None  # adaptive network size: output genes point into the first cols_start columns
    grow_after: int = 100  # ... and one more column after this many generations without improvement
    # Recurrent genotypes (issue 22; cgpann.genome): in as_dict() only when on, so every earlier file reads the same.
    recurrence: float = 0.0  # node-level: probability that a drawn connection points at/after its node (previous value)
    output_feedback: bool = False  # the output genes' values at the previous decision are extra genome inputs
    # The network's weight range (cgpann.genome): a network weight is weight_range x its gene in [-1, 1]; in as_dict()
    # only when not 1, so every earlier file reads the same.
    weight_range: float = 1.0
    # The Lamarckian hybrid (cgpann.tuning): "cma" tunes the parent's active weights by CMA-ES at moments.
    tune_weights: str = "none"
    tune_when: str = "improve"  # or "every:K": after every K-th generation
    tune_evals: int = 200  # evaluations per tuning (at most)
    tune_sigma: float = 0.2  # CMA-ES's initial step size

    OPTIONS: ClassVar[dict[str, tuple[str, ...]]] = {
        "cgpann": (*CGP_OPTIONS, "mutation_rate", "mutation_mode", "no_skip", *OPERATOR_OPTIONS),
        "random-search": CGP_OPTIONS,
    }
    SUMMARY: ClassVar[dict[str, str]] = {
        "cgpann": "the paper's (1+4)-ES over CGPANN genotypes",
        "random-search": "fresh random CGPANN genotypes until one reaches the goal",
    }
    CHAMPION_FORMAT: ClassVar[str] = "cgpann-genome/1"
    HISTORY: ClassVar[str] = "parent"
    OPERATOR_DEFAULTS: ClassVar[dict[str, object]] = {
        "weight_sigma": None,
        "sigma_adaptation": "none",
        "rate_adaptation": "none",
        "rate_window": 10,
        "cols_start": None,
        "grow_after": 100,
        "tune_weights": "none",
        "tune_when": "improve",
        "tune_evals": 200,
        "tune_sigma": 0.2,
    }

    def __post_init__(self) -> None:
        if isinstance(self.functions, list):  # as read back from JSON
            object.__setattr__(self, "functions", tuple(self.functions))
        r = self.weight_range
        if isinstance(r, int) and not isinstance(r, bool):  # --weight-range 4 and 4.0 are one configuration
            object.__setattr__(self, "weight_range", float(r))
        super().__post_init__()

    MEMORY_OPTIONS: ClassVar[str] = "--recurrence P (node-level) or --output-feedback"

    @property
    def memory(self) -> bool:
        """True when the evolved networks keep values from one decision to the next (recurrent)."""
        return self.recurrence > 0 or self.output_feedback

    def check(self) -> None:
        """The genotype shape and the mutation operator are valid (ValueError naming the problem)."""
        p = self.recurrence
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= p <= 1.0:
            raise ValueError(f"recurrence (--recurrence) must be a probability in [0, 1]; got {p!r}")
        if not isinstance(self.output_feedback, bool):
            raise ValueError(f"output_feedback (--output-feedback) must be true or false; got {self.output_feedback!r}")
        self.spec()
        self._check_operators()
        self.mutation()  # validates rate, mode and the weight operator

    def _check_operators(self) -> None:
        """The operator options' own errors, naming the option."""
        if self.weight_sigma is not None and not isinstance(self.weight_sigma, (int, float)):
            raise ValueError(f"weight_sigma (--weight-sigma) must be a number; got {self.weight_sigma!r}")
        if self.sigma_adaptation != "none" and self.weight_sigma is None:
            raise ValueError(
                f"sigma_adaptation (--sigma-adaptation) {self.sigma_adaptation!r} needs weight_sigma "
                "(--weight-sigma), its starting value"
            )
        if self.mutation_mode == "single" and self.method != "cgpann":
            raise ValueError("mutation_mode (--mutation-mode) 'single' is for the cgpann method")
        if self.rate_window != 10 and self.rate_adaptation == "none":
            raise ValueError(
                "rate_window (--rate-window) is for an adapted rate: give rate_adaptation (--rate-adaptation)"
            )
        if self.cols_start is not None and (
            isinstance(self.cols_start, bool)
            or not isinstance(self.cols_start, int)
            or not 1 <= self.cols_start <= self.cols
        ):
            raise ValueError(
                f"cols_start (--cols-start) must be an integer in [1, cols={self.cols}]; got {self.cols_start!r}"
            )
        if isinstance(self.grow_after, bool) or not isinstance(self.grow_after, int) or self.grow_after < 1:
            raise ValueError(f"grow_after (--grow-after) must be an integer >= 1; got {self.grow_after!r}")
        if self.grow_after != 100 and self.cols_start is None:
            raise ValueError(
                "grow_after (--grow-after) is for an adaptive network size: give cols_start (--cols-start)"
            )
        if self.cols_start is not None and self.method != "cgpann":
            raise ValueError("cols_start (--cols-start) is for the cgpann method")
        if self.rate_adaptation != "none" and self.method != "cgpann":
            raise ValueError("rate_adaptation (--rate-adaptation) is for the cgpann method")
        self._check_tuning()

    def _check_tuning(self) -> None:
        """The weight tuning's options (cgpann.tuning), naming the option."""
        if self.tune_weights not in TUNE_METHODS:
            raise ValueError(f"tune_weights (--tune-weights) must be one of {TUNE_METHODS}; got {self.tune_weights!r}")
        if self.tune_weights == "none":
            for k in TUNE_OPTIONS:
                if getattr(self, k) != self.OPERATOR_DEFAULTS[k]:
                    flag = "--" + k.replace("_", "-")
                    raise ValueError(f"{k} ({flag}) is for weight tuning: give tune_weights (--tune-weights cma)")
            return
        if self.method != "cgpann":
            raise ValueError("tune_weights (--tune-weights) is for the cgpann method")
        if self.task.init == "random" and self.task.init_draw == "evaluation":
            raise ValueError("tune_weights (--tune-weights) needs a start fixed per run, not one drawn per evaluation")
        if self.task.fitness != "steps":
            raise ValueError(
                f"tune_weights (--tune-weights) tunes on decisions survived (fitness steps); the task's fitness is "
                f"{self.task.fitness!r}"
            )
        self.tuning()

    def tuning(self) -> Tuning | None:
        """The weight tuning of this run (None: off); a bad value raises ValueError naming the option."""
        if self.tune_weights == "none":
            return None
        return Tuning(self.tune_weights, self.tune_when, self.tune_evals, self.tune_sigma)

    @classmethod
    def option_fields(cls, options: dict) -> dict:
        """Constructor fields from evolve options: ``no_skip`` is ``skip_identical=False``."""
        fields = dict(options)
        if "no_skip" in fields:
            fields["skip_identical"] = not fields.pop("no_skip")
        return fields

    def spec(self) -> GenomeSpec:
        """The genotype shape of this run."""
        return GenomeSpec(
            rows=self.rows,
            cols=self.cols,
            arity=self.arity,
            outputs=self.outputs,
            levels_back=self.levels_back,
            n_inputs=self.task.n_inputs,
            functions=self.functions,
            recurrence=float(self.recurrence),
            feedback=self.output_feedback,
            weight_range=self.weight_range,
        )

    def mutation(self) -> Mutation:
        """The mutation operator of this run."""
        return Mutation(
            self.mutation_rate,
            self.mutation_mode,
            self.weight_sigma,
            self.sigma_adaptation,
            self.rate_adaptation,
            self.rate_window,
            self.cols_start,
        )

    def as_dict(self) -> dict:
        """The configuration as JSON-ready values, keys in the order files have recorded them (cgpann.compat).

        The issue-26 operator options, the recurrence options and the weight range appear only when not at their
        default.
        """
        d = super().as_dict()
        for k, default in {
            **self.OPERATOR_DEFAULTS,
            "recurrence": 0.0,
            "output_feedback": False,
            "weight_range": 1.0,
        }.items():
            if d[k] == default:
                d.pop(k)
        return {**{k: d.pop(k) for k in CGPANN_CONFIG_KEYS if k in d}, **d}

    def genotypes(self):
        """The compiled loop's search space: every gene of this shape varies, mutated by this run's operator."""
        from cgpann.loop import Genotypes

        return Genotypes(self.spec(), self.mutation(), tuning=self.tuning())

    def optimizer(self, rng: np.random.Generator, seed: int, draw: str = "compiled") -> OnePlusLambda:
        """The ES (or random search) of the Python loop; ``draw`` "python-loop": the old loop's genomes (compat)."""
        spec = self.spec()
        draw_genome = Genome.random if draw == "compiled" else python_loop_genome

        if self.cols_start is not None and draw != "compiled":
            raise ValueError("an adaptive network size (cols_start) draws its genotypes itself: only draw='compiled'")
        self._check_draw(draw)

        def random_genome(r: np.random.Generator) -> Genome:
            if self.cols_start is not None:
                return random_limited(spec, r, self.cols_start)
            return draw_genome(spec, r)

        if self.method == "random-search":
            return RandomSearch(random_genome, rng)
        mutation = self.mutation()
        es = dict(
            rate_window=mutation.window,
            rate_min=rate_floor(spec.length),
            grow_after=self.grow_after if self.cols_start is not None else 0,
            cols_max=self.cols,
        )
        tuning = self.tuning()
        if tuning is not None:
            return TunedES(
                random_genome,
                mutation,
                rng,
                self.offspring,
                self.initial,
                tuning=tuning,
                goal=self.goal,
                max_evals=self.max_evals,
                **es,
            )
        return OnePlusLambda(random_genome, mutation, rng, self.offspring, self.initial, **es)

    def _check_draw(self, draw: str) -> None:
        """ValueError if a recurrent genotype is asked for with the old Python loop's draw (it has none)."""
        if draw != "compiled" and (self.recurrence > 0 or self.output_feedback):
            raise ValueError(
                "recurrent genotypes (recurrence > 0 or output_feedback) exist only with draw='compiled': the "
                "Python loop's draw (cgpann.compat) knows neither"
            )

    def champion(self, candidate: Genome, optimizer) -> Genome:
        """A copy of the best genome, without the reference ES's search state (its self-adapted sigma), as compiled."""
        champion = candidate.copy()
        champion.meta.pop(SIGMA_KEY, None)
        return champion

    def run_extras(self, source) -> dict:
        """The run's rate and column histories (from the optimizer or the compiled loop's outcome), when adapted."""
        return {
            "rate_history": source.rate_history if self.rate_adaptation != "none" else None,
            "cols_history": source.cols_history if self.cols_start is not None else None,
            "tuning": source.tuning if self.tune_weights != "none" else None,
        }

    def skip_rule(self) -> str:
        """The ES skips an offspring whose network equals its parent's (unless skip_identical is off)."""
        return "parent" if self.skip_identical and self.method == "cgpann" else "none"

    def run(self, seed: int, progress: ProgressFn | None = None) -> RunResult:
        """One run from a seed in the compiled loop."""
        return run_cgpann(self, seed, progress)


def run_cgpann(
    config: CGPANNConfig, seed: int, progress: ProgressFn | None = None, draw: str = "compiled"
) -> RunResult:
    """One independent run from a seed, in the compiled loop; see the module docstring for the counting rules.

    ``draw="python-loop"``: the initial genotypes are drawn as the Python loop drew them
    (cgpann.compat.python_loop_genome, as :func:`run_cgpann_reference` with that draw),
    so the compiled loop reproduces that loop's ES runs seed for seed. Random search draws
    every genotype afresh, so it takes only the compiled draw.
    """
    if not isinstance(config, CGPANNConfig):
        raise TypeError(
            f"run_cgpann runs a CGPANNConfig, not a {type(config).__name__}: run any method by config.run(seed)"
        )
    check_draw(draw)
    random_search = config.method == "random-search"
    if random_search and draw != "compiled":
        raise ValueError("random search draws every genotype afresh: only draw='compiled' runs in the compiled loop")
    if draw == "python-loop" and config.cols_start is not None:
        raise ValueError("an adaptive network size (cols_start) draws its genotypes itself: only draw='compiled'")
    config._check_draw(draw)
    spec = config.spec()

    def python_loop_population(rng: np.random.Generator) -> list[Genome]:  # drawn as OnePlusLambda's first ask
        return [python_loop_genome(spec, rng) for _ in range(config.initial)]

    return with_tuning_record(
        run_compiled(
            config,
            seed,
            config.genotypes(),
            progress,
            skip_identical=config.skip_identical,
            offspring=config.offspring,
            initial=config.initial,
            random_search=random_search,
            first=python_loop_population if draw == "python-loop" else None,
            grow_after=config.grow_after if config.cols_start is not None else 0,
        )
    )


def run_cgpann_reference(config: CGPANNConfig, seed: int, draw: str = "compiled") -> RunResult:
    """The same run as run_cgpann by the plain-Python ask/tell loop (slow; the compiled loop's reference).

    ``draw="python-loop"`` draws random genomes as the Python loop did before the compiled
    loop existed (cgpann.compat); the mutation stream is the same in both, so this
    reproduces, seed for seed, the runs committed by that loop.
    """
    check_draw(draw)
    if draw != "compiled" and config.tune_weights != "none":
        raise ValueError("weight tuning (tune_weights) runs with draw='compiled' only")
    return with_tuning_record(run_python(config, seed, optimizer=lambda rng, _seed: config.optimizer(rng, seed, draw)))


def with_tuning_record(result: RunResult) -> RunResult:
    """The run with its tuning record (cgpann.tuning) also in the champion's meta, when it tuned."""
    if result.tuning is not None:
        result.champion.meta["tuning"] = dict(result.tuning)
    return result
