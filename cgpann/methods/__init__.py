"""Every search method behind one registry: its configuration class, its run function, its options.

``METHODS[name]`` is a :class:`Method`: the configuration dataclass (with a seed it
fixes a run), the function running one seed (``run(config, seed, progress=None) ->
RunResult``), the champion format it writes and the command-line options that apply
to it. ``cgpann.evolve`` and ``analysis.study`` dispatch here, so a method is added in
one place. The run functions live beside their optimizers:

- ``cgpann``, ``random-search``: cgpann/experiment.py (the (1+4)-ES over CGPANN genotypes,
  and fresh random genotypes), champion ``cgpann-genome/1``;
- ``weights-es``: cgpann/baselines.py (the (1+4)-ES on a fixed 6-5-1 network's weights),
  ``cgpann-fixed-network/1``;
- ``neat`` (neat-python 2.0.0), ``cma-es`` (pycma), ``cosyne`` (ours): this package,
  ``cgpann-network/1``. neat-python and pycma are the optional extra ``baselines``.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Method:
    """One search method: where its configuration and run function live, and which CLI options apply."""

    name: str
    config_path: str  # "module:Class"
    run_path: str  # "module:function"
    champion_format: str
    options: tuple[str, ...]  # evolve options (argparse dest names) that apply to this method
    summary: str

    def _load(self, path: str):
        module, attr = path.split(":")
        return getattr(importlib.import_module(module), attr)

    @property
    def config_class(self) -> type:
        """The configuration dataclass."""
        return self._load(self.config_path)

    def run(self, config, seed: int, progress=None):
        """One run of this method from a seed."""
        fn = self._load(self.run_path)
        if self.name == "weights-es":  # its run function takes no progress callback
            return fn(config, seed)
        return fn(config, seed, progress)


CGP_OPTIONS = ("rows", "cols", "arity", "outputs", "levels_back", "functions")
OPERATOR_OPTIONS = (
    "weight_sigma",
    "sigma_adaptation",
    "rate_adaptation",
    "rate_window",
    "cols_start",
    "grow_after",
)  # issue 26's mutation operators (cgpann.mutation)
METHODS: dict[str, Method] = {
    m.name: m
    for m in (
        Method(
            "cgpann",
            "cgpann.experiment:RunConfig",
            "cgpann.experiment:run_evolution",
            "cgpann-genome/1",
            (*CGP_OPTIONS, "mutation_rate", "mutation_mode", "no_skip", *OPERATOR_OPTIONS),
            "the paper's (1+4)-ES over CGPANN genotypes",
        ),
        Method(
            "random-search",
            "cgpann.experiment:RunConfig",
            "cgpann.experiment:run_evolution",
            "cgpann-genome/1",
            CGP_OPTIONS,
            "fresh random CGPANN genotypes until one reaches the goal",
        ),
        Method(
            "weights-es",
            "cgpann.baselines:WeightsESConfig",
            "cgpann.baselines:run_weights_es",
            "cgpann-fixed-network/1",
            ("hidden", "mutation_rate"),
            "the (1+4)-ES on the weights of a fixed 6-H-1 tanh network",
        ),
        Method(
            "neat",
            "cgpann.methods.neat:NEATConfig",
            "cgpann.methods.neat:run_neat",
            "cgpann-network/1",
            ("pop_size",),
            "NEAT through neat-python 2.0.0, the published double-pole settings",
        ),
        Method(
            "cma-es",
            "cgpann.methods.cmaes:CMAESConfig",
            "cgpann.methods.cmaes:run_cmaes",
            "cgpann-network/1",
            ("hidden", "sigma0", "popsize"),
            "CMA-ES (pycma) on the weights of a fixed 6-H-1 tanh network",
        ),
        Method(
            "cosyne",
            "cgpann.methods.cosyne:CoSyNEConfig",
            "cgpann.methods.cosyne:run_cosyne",
            "cgpann-network/1",
            ("hidden", "pop_size", "mutation_prob"),
            "CoSyNE (Gomez et al. 2008) on the weights of a fixed 6-H-1 tanh network",
        ),
    )
}


class UnknownMethod(ValueError):
    """A method name that is not in the registry."""


def get_method(name: str) -> Method:
    """The registered method of this name; UnknownMethod listing the known ones."""
    if name not in METHODS:
        raise UnknownMethod(f"unknown method {name!r}; choose one of {', '.join(METHODS)}")
    return METHODS[name]


def config_from_dict(d: dict):
    """A stored configuration of any method (its ``method`` field picks the class; default cgpann)."""
    return get_method(d.get("method", "cgpann")).config_class.from_dict(d)


def run(config, seed: int, progress=None):
    """One run of the configuration's method from a seed (a RunResult)."""
    return get_method(config.method).run(config, seed, progress)


class MethodOptionError(ValueError):
    """A method option given to a method it does not apply to."""


def option_users(option: str) -> list[str]:
    """The methods an option (argparse dest name) applies to."""
    return [m.name for m in METHODS.values() if option in m.options]


def make_config(
    name: str,
    *,
    task,
    backend: str = "analytic",
    integrator: str = "rk4",
    max_evals: int = 100_000,
    model: str | None = None,
    **options,
):
    """The configuration of method ``name`` with the given method options (None: the method's default).

    MethodOptionError when an option does not apply to the method (e.g. ``rows`` for
    cma-es), naming the methods it does apply to.
    """
    m = get_method(name)
    given = {k: v for k, v in options.items() if v is not None}
    for k in given:
        if k not in m.options:
            flag = "--" + k.replace("-", "_").replace("_", "-")
            users = option_users(k)
            where = f"it applies to {', '.join(users)}" if users else "no method takes it"
            raise MethodOptionError(
                f"{flag} does not apply to --method {name} ({where}); {name} takes "
                f"{', '.join('--' + o.replace('_', '-') for o in m.options) or 'no method options'}"
            )
    kw = {("skip_identical" if k == "no_skip" else k): (not v if k == "no_skip" else v) for k, v in given.items()}
    if m.config_class.__name__ == "RunConfig":
        kw["method"] = name
    return m.config_class(task=task, backend=backend, integrator=integrator, max_evals=max_evals, model=model, **kw)


def option_defaults() -> dict[str, dict[str, object]]:
    """option -> {method: default value} from the configuration classes (for help texts)."""
    import dataclasses

    out: dict[str, dict[str, object]] = {}
    for m in METHODS.values():
        defaults = {f.name: f.default for f in dataclasses.fields(m.config_class)}
        for o in m.options:
            if o == "no_skip":
                continue
            if defaults.get(o) is not None:
                out.setdefault(o, {})[m.name] = defaults[o]
    return out
