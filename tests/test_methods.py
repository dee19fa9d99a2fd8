"""The methods of cgpann/methods: registry, counting loop, NEAT's translation, CMA-ES and CoSyNE ask/tell."""

import importlib.util
import json
import os
import random

import numba
import numpy as np
import pytest
from independent import generalization_successes

from cgpann import evolve, generalize
from cgpann.champion import ChampionError, NetworkChampion, load_champion
from cgpann.methods import METHODS, MethodOptionError, UnknownMethod, config_from_dict, get_method, make_config
from cgpann.methods.base import search
from cgpann.methods.cosyne import (
    CoSyNE,
    cauchy_mutation,
    one_point_crossover,
    permutation_probabilities,
    permute_subpopulations,
    recombine,
)
from cgpann.network import network_force
from cgpann.physics import PhysicsError, make_backend
from cgpann.task import CANONICAL, PAPER, make_task

# Only the tests that run neat-python or pycma (the optional extra "baselines") skip without them.
needs_neat = pytest.mark.skipif(importlib.util.find_spec("neat") is None, reason="needs neat-python (extra baselines)")
needs_cma = pytest.mark.skipif(importlib.util.find_spec("cma") is None, reason="needs pycma (extra baselines)")
NEAT_OR_CMA = {"neat": needs_neat, "cma-es": needs_cma}


def methods(*names: str) -> list:
    """Method names as parameters, each marked with the optional package it needs."""
    return [pytest.param(n, marks=NEAT_OR_CMA[n]) if n in NEAT_OR_CMA else n for n in names]


# --- the registry ------------------------------------------------------------------


def test_registry_names_every_method():
    assert set(METHODS) == {"cgpann", "random-search", "weights-es", "neat", "cma-es", "cosyne"}
    for name in METHODS:
        cfg = make_config(name, task=CANONICAL, max_evals=10)
        assert cfg.method == name
        assert config_from_dict(json.loads(json.dumps(cfg.as_dict()))).as_dict() == cfg.as_dict()


def test_unknown_method_and_option_that_does_not_apply():
    with pytest.raises(UnknownMethod, match="unknown method 'foo'"):
        get_method("foo")
    with pytest.raises(MethodOptionError, match=r"--rows does not apply to --method cma-es \(it applies to cgpann"):
        make_config("cma-es", task=PAPER, rows=5)
    with pytest.raises(MethodOptionError, match="--pop-size does not apply to --method cgpann"):
        make_config("cgpann", task=PAPER, pop_size=10)
    with pytest.raises(ValueError, match="pop_size must be >= 4"):
        make_config("cosyne", task=PAPER, pop_size=3)


def test_evolve_rejects_unknown_method_and_foreign_options(capsys):
    with pytest.raises(SystemExit) as e:
        evolve.main(["--method", "foo"])
    assert e.value.code == 2 and "invalid choice: 'foo'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        evolve.main(["--method", "cma-es", "--rows", "5"])
    assert e.value.code == 2 and "--rows does not apply to --method cma-es" in capsys.readouterr().err
    with pytest.raises(SystemExit) as e:
        evolve.main(["--method", "neat", "--hidden", "3"])
    assert "--hidden does not apply to --method neat" in capsys.readouterr().err


# --- the counting loop -------------------------------------------------------------


class _Cand:
    def __init__(self, fit, known=None):
        self.fit, self.known_fitness = fit, known

    def network(self):
        return self


class _Sim:
    def __init__(self):
        self.calls = 0

    def evaluate(self, net, starts, goal):
        self.calls += 1
        return np.array([net.fit])


class _Opt:
    generation = 0

    def __init__(self, batches):
        self.batches, self.told = list(batches), []

    def ask(self):
        return self.batches.pop(0)

    def tell(self, f):
        self.told.append(list(f))


def test_search_counts_in_order_stops_mid_generation_and_does_not_resimulate_known_fitness():
    opt = _Opt([[_Cand(3), _Cand(5)], [_Cand(5, known=5), _Cand(7), _Cand(10), _Cand(1)]])
    sim = _Sim()
    counted, performed, best, cand, history = search(
        opt, sim, goal=10, max_evals=100, start=np.zeros(6), start_rng=np.random.default_rng(0)
    )
    assert (counted, performed, best) == (5, 4, 10) and sim.calls == 4
    assert cand.fit == 10 and history == [[1, 3], [2, 5], [4, 7], [5, 10]]
    assert opt.told == [[3, 5]]  # the generation the goal was reached in is not told
    opt = _Opt([[_Cand(1), _Cand(2), _Cand(3)]] * 10)
    assert search(opt, _Sim(), 10, 7, np.zeros(6), np.random.default_rng(0))[:3] == (7, 7, 3)


def test_known_fitness_is_resimulated_when_every_evaluation_draws_its_start():
    opt = _Opt([[_Cand(5, known=5), _Cand(10)]])
    sim = _Sim()
    assert search(opt, sim, 10, 100, None, np.random.default_rng(0))[:2] == (2, 2) and sim.calls == 2


class _Net(_Cand):
    """A candidate whose network has a key: two with the same key are the same network."""

    def __init__(self, fit, key):
        super().__init__(fit)
        self._key = key

    def key(self):
        return self._key


def _es(cands):
    """A (1+2)-ES with 3 initial candidates, drawing the given candidates in order (random and mutate alike)."""
    from cgpann.es import OnePlusLambda

    it = iter(cands)
    return OnePlusLambda(lambda r: next(it), lambda parent, r: next(it), np.random.default_rng(0), 2, 3)


def test_search_rules_history_and_skip_worked_by_hand():
    # initial 3 (fitness 1, 3, 2): parent = the 2nd (3); generation 1: 3 (same network as the parent) and 4;
    # generation 2: 6 reaches the goal at the 6th evaluation, mid generation
    def cands():
        return [_Net(1, "a"), _Net(3, "b"), _Net(2, "c"), _Net(99, "b"), _Net(4, "d"), _Net(6, "e"), _Net(0, "f")]

    z, rng = np.zeros(6), np.random.default_rng(0)
    es, sim = _es(cands()), _Sim()
    counted, performed, best, cand, history = search(es, sim, 6, 100, z, rng, skip="parent", history="parent")
    # the 4th has the parent's network: counted with the parent's fitness (3, not its scripted 99), not simulated;
    # the ES is told every generation, the last one's evaluated prefix too: parent changes at 3 (3), 5 (4), 6 (6)
    assert (counted, performed, best, cand.fit, sim.calls) == (6, 5, 6, 6, 5)
    assert history == [[3, 3], [5, 4], [6, 6]] and es.generation == 3
    es, sim = _es(cands()), _Sim()
    counted, performed, best, _, history = search(es, sim, 6, 100, z, rng, skip="none", history="best")
    # nothing skipped: the 4th is simulated (99 >= the goal ends the run there); history at each new best;
    # the generation the run ends in is not told
    assert (counted, performed, best, sim.calls) == (4, 4, 99, 4)
    assert history == [[1, 1], [2, 3], [4, 99]] and es.generation == 1
    with pytest.raises(ValueError, match="skip must be one of"):
        search(_es(cands()), _Sim(), 6, 100, z, rng, skip="identical")


def test_old_import_paths_are_the_objects_at_their_new_homes():
    from cgpann.compat import OLD_IMPORT_PATHS

    def obj(path):
        module, name = path.split(":")
        return getattr(importlib.import_module(module), name)

    for old, new in OLD_IMPORT_PATHS.items():
        assert obj(old) is obj(new), old


def test_every_method_config_says_its_options_and_runs_through_its_class():
    from cgpann.methods import CONFIG_CLASSES

    assert {name for cls in CONFIG_CLASSES for name in cls.OPTIONS} == set(METHODS)
    for name, m in METHODS.items():
        assert isinstance(m.config_class, type) and name in m.config_class.OPTIONS and m.summary
        assert make_config(name, task=PAPER, max_evals=5).method == name
    from cgpann.methods.cgpann import run_cgpann

    with pytest.raises(TypeError, match="run_cgpann runs a CGPANNConfig, not a CoSyNEConfig"):
        run_cgpann(make_config("cosyne", task=PAPER, max_evals=5), 0)


def test_an_analytic_evolve_run_does_not_import_mujoco(tmp_path):
    import subprocess
    import sys

    code = (
        "import sys; from cgpann import evolve; "
        f"rc = evolve.main(['--rows', '2', '--cols', '2', '--runs', '1', '--workers', '1', '--max-evals', '20', "
        f"'--goal', '20', '--out', {str(tmp_path / 'e')!r}]); "
        "print(rc, 'mujoco' in sys.modules, 'cgpann.physics.mujoco_backend' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=600)
    assert out.stdout.split()[-3:] == ["0", "False", "False"], out.stderr[-2000:]


# --- NEAT ----------------------------------------------------------------------------

ALL_ACTIVATIONS = "sigmoid tanh identity relu clamped sin gauss abs"


def _random_neat_genomes(n_inputs, seed, n=30, mutations=12):
    from cgpann.methods.neat import make_neat_config, neat_config_text

    text = neat_config_text(n_inputs, 10, 1000)
    for a, b in (
        ("activation_options      = sigmoid", f"activation_options      = {ALL_ACTIVATIONS}"),
        ("activation_default      = sigmoid", "activation_default      = random"),
        ("activation_mutate_rate  = 0.0", "activation_mutate_rate  = 0.5"),
        ("response_init_stdev     = 0.0", "response_init_stdev     = 1.0"),
        ("response_mutate_rate    = 0.0", "response_mutate_rate    = 0.5"),
        ("response_mutate_power   = 0.0", "response_mutate_power   = 0.5"),
        ("node_add_prob           = 0.03", "node_add_prob           = 0.5"),
        ("conn_add_prob           = 0.05", "conn_add_prob           = 0.7"),
        ("enabled_mutate_rate     = 0.0", "enabled_mutate_rate     = 0.1"),
        ("initial_connection      = full_direct", "initial_connection      = partial_direct 0.5"),
    ):
        assert a in text
        text = text.replace(a, b)
    config = make_neat_config(text)
    random.seed(seed)
    from neat.innovation import InnovationTracker

    config.genome_config.innovation_tracker = InnovationTracker()
    genomes = []
    for k in range(n):
        g = config.genome_type(k)
        g.configure_new(config.genome_config)
        for _ in range(mutations):
            g.mutate(config.genome_config)
        genomes.append(g)
    return config, genomes


@numba.njit(cache=True)
def _force(state, net, ctrl, n_slots):
    return network_force(state, np.empty(n_slots), net, ctrl)


@needs_neat
@pytest.mark.parametrize("n_inputs", [6, 7])
def test_neat_translation_equals_neat_python_activate(n_inputs):
    """Our compiled network gives neat-python 2.0.0's outputs (and NEAT 1.2's force) to round-off."""
    import neat

    from cgpann.methods.neat import to_network

    config, genomes = _random_neat_genomes(n_inputs, seed=n_inputs)
    rng = np.random.default_rng(0)
    task = CANONICAL if n_inputs == 7 else make_task("paper", inputs="scaled", force="continuous")
    index, scale = task.control()[:2]
    worst_out = worst_force = 0.0
    sizes = []
    for g in genomes:
        ff = neat.nn.FeedForwardNetwork.create(g, config)
        net_raw = to_network(g, config, output_map=(1.0, 0.0))
        net = to_network(g, config)
        sizes.append(net.n_nodes)
        for _ in range(20):
            state = rng.uniform(-2.0, 2.0, 6)
            x = np.where(index >= 0, state[np.maximum(index, 0)] * scale, scale)
            out = ff.activate(list(x))[0]
            worst_out = max(worst_out, abs(net_raw.output(state, task) - out))
            f = _force(state, net.arrays(), task.control(), net.n_inputs + net.n_nodes)
            worst_force = max(worst_force, abs(f - 10.0 * min(1.0, max(-1.0, (out - 0.5) * 2.0))))
    assert max(sizes) > 3  # hidden nodes were added
    assert worst_out <= 1e-12 and worst_force <= 1e-11, (worst_out, worst_force)


@needs_neat
def test_neat_ask_tell_counts_elites_without_resimulating_them(analytic):
    from cgpann.methods.neat import NEAT, NEATConfig, run_neat

    opt = NEAT(7, 30, 100_000, seed=1)
    first = opt.ask()
    assert len(first) == 30 and all(c.known_fitness is None for c in first)
    told = {c.key: float(i) for i, c in enumerate(first)}
    opt.tell(list(told.values()))
    second = opt.ask()
    known = [c for c in second if c.known_fitness is not None]
    assert known and all(c.known_fitness == told[c.key] for c in known)  # elites carry the fitness they were told
    assert all(c.key not in told for c in second if c.known_fitness is None)  # everything else is a new genome
    with pytest.raises(ValueError, match="tell needs 30 fitnesses"):
        opt.tell([1.0])
    r = run_neat(NEATConfig(task=CANONICAL, max_evals=400, pop_size=50), seed=3)
    assert r.evaluations == 400 and r.evaluations_performed < 400  # elites re-counted, not re-simulated
    assert r.champion.network().n_inputs == 7 and r.champion.meta["neat_python"] == "2.0.0"
    again = run_neat(NEATConfig(task=CANONICAL, max_evals=400, pop_size=50), seed=3)
    assert (again.evaluations_performed, again.best_fitness, again.history) == (
        r.evaluations_performed,
        r.best_fitness,
        r.history,
    )


# --- CMA-ES --------------------------------------------------------------------------


@needs_cma
def test_cmaes_ask_tell_restarts_and_writes_nothing(tmp_path, monkeypatch):
    from cgpann.methods.cmaes import CMAES

    monkeypatch.chdir(tmp_path)
    opt = CMAES(7, 5, np.random.default_rng(0))
    batch = opt.ask()
    assert len(batch) == 4 + int(3 * np.log(40)) and batch[0].network().n_inputs == 7
    assert batch[0].weights.shape == (40,)
    with pytest.raises(ValueError, match="tell needs"):
        opt.tell([1.0])
    opt.tell([1.0] * len(batch))  # a flat landscape: pycma stops, we restart
    assert opt.restarts == 1 and opt.run_info()["cma_stop_reasons"]
    b2 = opt.ask()
    opt.tell([float(i) for i in range(len(b2))])
    assert opt.generation == 2
    assert os.listdir(tmp_path) == []  # no outcmaes/ or any other file


# --- CoSyNE --------------------------------------------------------------------------


def test_cosyne_crossover_and_mutation():
    rng = np.random.default_rng(0)
    a, b = np.arange(10.0), -np.arange(10.0) - 1
    c1, c2 = one_point_crossover(a, b, rng)
    p = int(np.argmax(c1 < 0))
    assert 1 <= p <= 9 and np.array_equal(c1, np.r_[a[:p], b[p:]]) and np.array_equal(c2, np.r_[b[:p], a[p:]])
    w = np.zeros(100_000)
    m = cauchy_mutation(w, 0.3, 0.3, rng)
    changed = m != 0
    assert abs(changed.mean() - 0.3) < 0.01
    assert abs(np.median(np.abs(m[changed])) - 0.3) < 0.01  # |Cauchy(0, s)| has median s
    kids = recombine(np.array([a, b]), 3, 0.0, 0.3, rng)
    assert kids.shape == (3, 10) and all(set(np.abs(k)) <= set(range(11)) for k in kids)


def test_cosyne_permutation():
    f = np.array([10.0, 5.0, 0.0])
    p = permutation_probabilities(f, n=4)
    assert p[0] == 0.0 and p[2] == 1.0 and np.isclose(p[1], 1 - 0.5**0.25)
    assert np.all(permutation_probabilities(np.array([3.0, 3.0]), 4) == 1.0)
    rng = np.random.default_rng(1)
    P = rng.normal(size=(8, 5))
    prob = np.array([0.0, 1, 1, 1, 1, 1, 0, 0])
    Q = permute_subpopulations(P, prob, rng)
    for i in range(5):
        assert sorted(Q[:, i]) == sorted(P[:, i])  # each subpopulation keeps its weights
    assert np.array_equal(Q[[0, 6, 7]], P[[0, 6, 7]])  # unmarked rows untouched
    assert not np.array_equal(Q[1:6], P[1:6])


def test_cosyne_generation_keeps_the_best_network_and_replaces_the_worst():
    opt = CoSyNE(7, 5, np.random.default_rng(2), pop_size=12)
    before = opt.P.copy()
    assert len(opt.ask()) == 12 and opt.ask()[0].network().n_inputs == 7
    f = np.arange(12.0)  # row 11 best, rows 0..2 the worst quarter
    opt.tell(f)
    assert np.array_equal(opt.P[0], before[11])  # the best network survives intact, first
    old = {tuple(r) for r in before}
    assert sum(tuple(r) not in old for r in opt.P) >= opt.offspring  # children (and permuted rows) are new
    with pytest.raises(ValueError, match="tell needs 12"):
        opt.tell([1.0])


# --- the canonical task's 7-input networks; champion files -----------------------------


@pytest.mark.parametrize("method", methods("weights-es", "neat", "cma-es", "cosyne", "cgpann"))
def test_every_method_runs_seven_input_networks_on_the_canonical_task(method):
    r = get_method(method).run(make_config(method, task=make_task("canonical", goal=50), max_evals=60), 0)
    net = r.champion.network()
    assert net.n_inputs == 7 and r.evaluations <= 60
    assert r.champion.meta["task"]["bias_input"] == 0.5
    with pytest.raises(PhysicsError, match="reads 7 inputs but the task gives 6"):
        make_backend("analytic", task=PAPER).evaluate(net, np.zeros((1, 6)), 10)


def test_network_champion_round_trip_and_bad_files(tmp_path):
    from cgpann.methods.cosyne import run_cosyne

    r = run_cosyne(make_config("cosyne", task=CANONICAL, max_evals=40), 1)
    path = tmp_path / "c.json"
    r.champion.save(path)
    back = load_champion(path)
    assert isinstance(back, NetworkChampion) and back.network().key() == r.champion.network().key()
    assert back.meta["seed"] == 1 and json.loads(path.read_text())["format"] == "cgpann-network/1"
    doc = json.loads(path.read_text())
    doc["nodes"][0]["function"] = "swish"
    path.write_text(json.dumps(doc))
    with pytest.raises(ChampionError, match="unknown function 'swish'"):
        load_champion(path)
    path.write_text('{"format": "other/1"}')
    with pytest.raises(ChampionError, match="unknown champion format 'other/1'"):
        load_champion(path)
    path.write_text("{not json")
    with pytest.raises(ChampionError, match="not valid JSON"):
        load_champion(path)


@pytest.mark.parametrize("method", methods("neat", "cma-es", "cosyne"))
def test_evolve_and_generalize_every_new_method(tmp_path, method, capsys):
    out = tmp_path / method
    rc = evolve.main(
        [
            "--method",
            method,
            "--task",
            "canonical",
            "--runs",
            "1",
            "--workers",
            "1",
            "--goal",
            "200",
            "--max-evals",
            "300",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["method"] == method and summary["runs"][0]["evaluations"] <= 300
    champ = out / "champions" / "seed-0.json"
    assert json.loads(champ.read_text())["format"] == "cgpann-network/1"
    capsys.readouterr()
    assert generalize.main([str(champ), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["successes"] == generalization_successes(load_champion(champ))


@needs_neat
def test_review_records_a_network_champion(tmp_path, capsys):
    from analysis import review
    from cgpann.methods.neat import run_neat
    from cgpann.recording import network_layout

    r = run_neat(make_config("neat", task=CANONICAL, max_evals=200, pop_size=20), 0)
    path = tmp_path / "neat.json"
    r.champion.save(path)
    nodes, edges = network_layout(load_champion(path))
    net = r.champion.network()
    assert sum(n["kind"] == "input" for n in nodes) == 7 and sum(n["kind"] == "neuron" for n in nodes) == net.n_nodes
    assert sum(e["kind"] == "connection" for e in edges) == int(net.fan_in.sum())
    assert sum(e["kind"] == "output" for e in edges) == len(net.outputs)
    assert review.main([str(path), "--steps", "50", "--rrd", str(tmp_path / "r.rrd")]) == 0
    assert (tmp_path / "r.rrd").stat().st_size > 0 and "analytic" in capsys.readouterr().out


@needs_neat
@needs_cma
def test_quick_study_with_the_table4_cells(tmp_path):
    from analysis import study

    out = tmp_path / "t4"
    args = [
        "--sizes",
        "3",
        "--goal",
        "100",
        "--max-evals",
        "200",
        "--runs",
        "2",
        "--workers",
        "1",
        "--cells",
        "T4-*",
        "--out",
        str(out),
    ]
    assert study.main([*args, "--no-figures"]) == 0
    files = sorted(p.relative_to(out / "runs").as_posix() for p in (out / "runs").glob("*/seed-?.json"))
    folders = {f.split("/")[0] for f in files}
    assert len(files) == 24 and {"IV-cgpann", "IV-random-search", "IV-weights-es"} <= folders
    assert {"T4-canonical-neat", "T4-paper-cma-es", "T4-canonical-cosyne"} <= folders
    report = (out / "report.md").read_text()
    assert "Table IV on equal terms" in report and "### Paper task" in report and "### Canonical task" in report
    assert "| CNE (published) |" in report and "NEAT 3,600" in report
    doc = json.loads((out / "runs" / "T4-canonical-neat" / "seed-1.json").read_text())
    assert doc["config"]["method"] == "neat"
    champion = load_champion(out / "runs" / "T4-canonical-neat" / "seed-1.champion.json")
    assert doc["generalization"]["successes"] == generalization_successes(champion)
    assert json.loads((out / "runs" / "T4-canonical-neat" / "seed-1.champion.json").read_text())["format"] == (
        "cgpann-network/1"
    )
    assert study.main([*args, "--no-figures"]) == 0  # again: every run file and champion is recognised, none re-run
    assert not list(out.glob("runs/*/*corrupt*")) and len(list((out / "runs").glob("*/seed-?.json"))) == 24
    assert study.main([*args, "--report-only"]) == 0 and (out / "fig-table4-canonical.png").exists()
