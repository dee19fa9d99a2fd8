"""Every search method behind one registry: ``METHODS[name]``, a :class:`Method` holding its configuration class.

A method's configuration class (a :class:`~cgpann.methods.base.MethodConfig`) fixes a
run with a seed, says the command-line options that apply to it (``OPTIONS``), its
one-line summary, its champion format, makes its optimizer and its champion, and runs
one seed (``config.run(seed, progress=None) -> RunResult``). ``cgpann.evolve`` and
``analysis.study`` dispatch here, so a method is added in one place: its module here
and its class in ``CONFIG_CLASSES``.

- ``cgpann``, ``random-search``: :mod:`cgpann.methods.cgpann` (the (1+4)-ES over CGPANN
  genotypes, and fresh random genotypes; one class, its ``method`` field), champion
  ``cgpann-genome/1``;
- ``weights-es``: :mod:`cgpann.methods.weights_es` (the (1+4)-ES on a fixed 6-5-1
  network's weights), ``cgpann-fixed-network/1``;
- ``neat`` (neat-python 2.0.0), ``cma-es`` (pycma), ``cosyne`` (ours): ``cgpann-network/1``.
  neat-python and pycma are the optional extra ``baselines``, imported when a run starts.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from cgpann.methods.base import MethodConfig, ProgressFn, RunResult
from cgpann.methods.cgpann import CGPANNConfig
from cgpann.methods.cmaes import CMAESConfig
from cgpann.methods.cosyne import CoSyNEConfig
from cgpann.methods.neat import NEATConfig
from cgpann.methods.weights_es import WeightsESConfig

CONFIG_CLASSES: tuple[type[MethodConfig], ...] = (CGPANNConfig, WeightsESConfig, NEATConfig, CMAESConfig, CoSyNEConfig)


@dataclass(frozen=True)
class Method:
    """One search method: its name and configuration class (which says the rest)."""

    name: str
    config_class: type[MethodConfig]

    @property
    def options(self) -> tuple[str, ...]:
        """Evolve options (argparse dest names) that apply to this method."""
        return self.config_class.OPTIONS[self.name]

    @property
    def summary(self) -> str:
        """One line for --help."""
        return self.config_class.SUMMARY[self.name]

    @property
    def champion_format(self) -> str:
        """The format of the champion files it writes."""
        return self.config_class.CHAMPION_FORMAT

    def run(self, config: MethodConfig, seed: int, progress: ProgressFn | None = None) -> RunResult:
        """One run of this method from a seed."""
        return config.run(seed, progress)


METHODS: dict[str, Method] = {name: Method(name, cls) for cls in CONFIG_CLASSES for name in cls.OPTIONS}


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


def run(config: MethodConfig, seed: int, progress: ProgressFn | None = None) -> RunResult:
    """One run of the configuration's method from a seed."""
    return config.run(seed, progress)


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
) -> MethodConfig:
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
    cls = m.config_class
    fields = cls.option_fields(given)
    return cls(
        task=task, backend=backend, integrator=integrator, max_evals=max_evals, model=model, method=name, **fields
    )


def option_defaults() -> dict[str, dict[str, object]]:
    """option -> {method: default value} from the configuration classes (for help texts)."""
    out: dict[str, dict[str, object]] = {}
    for m in METHODS.values():
        defaults = {f.name: f.default for f in dataclasses.fields(m.config_class)}
        for o in m.options:
            if defaults.get(o) is not None:  # a flag without a field of its name (no_skip) has no default shown
                out.setdefault(o, {})[m.name] = defaults[o]
    return out
