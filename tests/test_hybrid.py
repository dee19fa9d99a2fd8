"""Issue 26's Lamarckian hybrid (cgpann.tuning): CGP searches the topology, CMA-ES tunes the active weights.

The write-back against a hand-worked genotype (pycma driven here directly, from the rule's seed),
exact counts with a scripted physics worked out by hand (tuning evaluations counted, the goal
reached mid tuning, the budget exact, the tie rule), the compiled loop equal to the reference
ES, the record in files, and bad option values refused naming the option.
"""

import json

import cma
import numpy as np
import pytest
from runs import same_run
from test_rules_counting import GOAL, ScriptedSim

from cgpann import loop
from cgpann.experiment import RunConfig, run_evolution, run_evolution_reference
from cgpann.genome import Genome, GenomeSpec
from cgpann.loop import Genotypes, run_search
from cgpann.methods import MethodOptionError, make_config
from cgpann.methods.base import search
from cgpann.methods.cgpann import CGPANNConfig
from cgpann.mutation import Mutation
from cgpann.starts import ZERO
from cgpann.task import make_task
from cgpann.tuning import TunedES, Tuner, Tuning, active_weights, parse_when, with_weights

SPEC = GenomeSpec(rows=1, cols=3, arity=2, outputs=1)
# Gene order per node: conn0, conn1, w0, w1, sw0, sw1, function (7 genes); the weight genes are 2, 3, 9, 10, 16, 17.
WEIGHT_GENES = np.array([2, 3, 9, 10, 16, 17])


def hand() -> Genome:
    """1 row x 3 columns, arity 2, 1 output -> node 2 (id 8).

    Node 0 (id 6): inputs x, x_dot, both switched on -> active, both weights active.
    Node 1 (id 7): reads node 0 and theta1 -> nobody reads it: junk (its weights inactive).
    Node 2 (id 8): reads node 0 (on) and theta1_dot (switched off) -> active, only weight 0 active.
    Active weights, in gene order: (node 0, input 0), (0, 1), (2, 0).
    """
    g = Genome(
        SPEC,
        np.array([[0, 1], [6, 2], [6, 3]]),
        np.array([[0.5, -0.25], [0.75, 0.1], [-0.5, 0.3]]),
        np.array([[True, True], [True, True], [True, False]]),
        np.array([0, 1, 0]),
        np.array([8]),
    )
    g.validate()
    return g


ACTIVE = (np.array([0, 0, 2]), np.array([0, 1, 0]))


def test_active_weights_by_hand():
    where = active_weights(hand())
    assert [w.tolist() for w in where] == [a.tolist() for a in ACTIVE]


def pycma_candidates(x0, sigma: float, u: float) -> list[np.ndarray]:
    """The first population pycma samples from x0, seeded by the rule 1 + floor(u (2^31 - 2)), bounded to [-1, 1]."""
    opts = {"seed": 1 + int(u * (2**31 - 2)), "bounds": [-1, 1], "verbose": -9, "verb_log": 0, "verb_disp": 0}
    return [np.asarray(x) for x in cma.CMAEvolutionStrategy(np.asarray(x0, float), sigma, opts).ask()]


def compiled_hand(script, tuning: Tuning, max_evals: int = 100, seed: int = 0, skip: bool = False):
    """The compiled loop on the scripted physics: the hand genome's weights alone vary, given as the first generation."""
    sim = ScriptedSim(script)
    genotypes = Genotypes(SPEC, Mutation(0.2), template=hand(), varying=WEIGHT_GENES, tuning=tuning)
    rng = np.random.default_rng(seed)
    out = run_search(
        genotypes, sim, GOAL, max_evals, ZERO, rng, np.random.default_rng(99), skip, population=[hand()] * 5
    )
    return out, sim


def test_the_compiled_loop_writes_the_tuned_weights_into_the_active_genes_only():
    """The third candidate of the first tuning reaches the goal: the champion is the hand genome with exactly
    pycma's third candidate in its three active weight genes (the first uniform of the evolution stream seeds it:
    a given first generation draws none)."""
    tuning = Tuning(evals=5, sigma=0.4)
    out, sim = compiled_hand([1, 2, 3, 4, 5, 0, 0, GOAL], tuning)
    assert (out.evaluations, out.best_fitness) == (8, GOAL)
    u = np.random.default_rng(0).random()
    x = pycma_candidates([0.5, -0.25, -0.5], 0.4, u)[2]
    expect = hand()
    expect.weights[0, 0], expect.weights[0, 1], expect.weights[2, 0] = x
    assert np.array_equal(out.best.weights, expect.weights)
    assert not np.array_equal(out.best.weights, hand().weights)
    for genes in ("connections", "switches", "functions", "outputs"):
        assert np.array_equal(getattr(out.best, genes), getattr(hand(), genes))
    assert out.tuning == {"tunings": 1, "evaluations": 3, "improved": 1}
    assert out.history == [[5, 5], [8, GOAL]]


def test_the_reference_writes_back_exactly_the_tuned_weights():
    g = hand()
    x = np.array([0.9, -0.8, 0.7])
    t = with_weights(g, ACTIVE, x)
    diff = np.argwhere(t.weights != g.weights).tolist()
    assert diff == [[0, 0], [0, 1], [2, 0]]
    assert t.weights[0, 0] == 0.9 and t.weights[0, 1] == -0.8 and t.weights[2, 0] == 0.7
    assert np.array_equal(g.weights, hand().weights)  # the parent is left as it was


def reference_hand(script, tuning: Tuning, max_evals: int = 100, seed: int = 0):
    """The reference ES (TunedES in methods.base.search) on the same scripted physics and genotypes."""
    sim = ScriptedSim(script)

    def mutate(parent, rng):  # the counts do not depend on the mutation
        child = parent.copy()
        child.weights[0, 0] = 2 * rng.random() - 1
        return child

    es = TunedES(lambda rng: hand(), mutate, np.random.default_rng(seed), tuning=tuning, goal=GOAL, max_evals=max_evals)
    counted, performed, best, cand, history = search(
        es, sim, GOAL, max_evals, ZERO, None, skip="none", history="parent"
    )
    return (counted, performed, best, history, es.tuning), es


# By hand (tune_evals 3: below pycma's population of 4 + floor(3 ln 3) = 7, so pycma's stops never end a tuning):
# gen 1: 1..5 (counted 5), parent 5, improved -> tuning: 0, 0, 0 (8), none better;
# gen 2: 0 x 4 (12), not improved; gen 3: 0, 6, 0, 0 (16), parent 6 -> tuning: 7, 0, 0 (19) -> parent 7 by write-back;
# gen 4: 0 x 4 (23); gen 5: 8, 0, 0, 0 (27), parent 8 -> tuning: 0, GOAL: the run stops there, at 29.
SCRIPT = [1, 2, 3, 4, 5, 0, 0, 0, 0, 0, 0, 0, 0, 6, 0, 0, 7, 0, 0, 0, 0, 0, 0, 8, 0, 0, 0, 0, GOAL]
HISTORY = [[5, 5], [16, 6], [19, 7], [27, 8], [29, GOAL]]


@pytest.mark.parametrize("which", ["compiled", "reference"])
def test_tuning_evaluations_are_counted_and_the_goal_stops_the_run_mid_tuning(which):
    tuning = Tuning(evals=3)
    if which == "compiled":
        out, sim = compiled_hand(SCRIPT, tuning)
        got = (out.evaluations, out.performed, out.best_fitness, out.history, out.tuning)
    else:
        got, _ = reference_hand(SCRIPT, tuning)
    assert got == (29, 29, GOAL, HISTORY, {"tunings": 3, "evaluations": 8, "improved": 2})


@pytest.mark.parametrize("which", ["compiled", "reference"])
@pytest.mark.parametrize(
    ("budget", "expect"),
    [
        (18, (18, 7, [[5, 5], [16, 6], [18, 7]], {"tunings": 2, "evaluations": 5, "improved": 1})),  # mid tuning
        (17, (17, 7, [[5, 5], [16, 6], [17, 7]], {"tunings": 2, "evaluations": 4, "improved": 1})),  # its first
        (16, (16, 6, [[5, 5], [16, 6]], {"tunings": 1, "evaluations": 3, "improved": 0})),  # ends at the moment
        (7, (7, 5, [[5, 5]], {"tunings": 1, "evaluations": 2, "improved": 0})),
    ],
)
def test_the_budget_is_exact_inside_a_tuning(which, budget, expect):
    """The run stops at max_evals counted, inside a tuning too; a better candidate found by then is written back."""
    tuning = Tuning(evals=3)
    if which == "compiled":
        out, _ = compiled_hand(SCRIPT, tuning, max_evals=budget)
        got = (out.evaluations, out.best_fitness, out.history, out.tuning)
    else:
        (counted, _, best, history, record), _ = reference_hand(SCRIPT, tuning, max_evals=budget)
        got = (counted, best, history, record)
    assert got == expect


def test_a_tie_keeps_the_parent():
    """A tuned candidate only as fit as the parent is not written back (ties keep the parent)."""
    script = [1, 2, 3, 4, 5, 5, 5, 5] + [0] * 8
    _, es = reference_hand(script, Tuning(evals=3), max_evals=16)
    assert es.tune_improved == 0 and np.array_equal(es.parent.weights[0, 1:], hand().weights[0, 1:])
    out, _ = compiled_hand(script, Tuning(evals=3), max_evals=16)
    assert out.tuning["improved"] == 0 and out.history == [[5, 5]]


def test_a_one_weight_tuning_that_pycma_cannot_rescale_ends_with_its_evaluations_counted():
    """pycma 4.6.0 raises "not yet initialized (dimension needed)" in a 1-D search whose step size hits its limit
    (CMA-ES/pycma#302): the run of issue 26's AB-paper-zero-cma300, seed 11, stopped on it. The tuning ends there."""
    t = Tuner(np.array([0.5]), 0.5, 1, 300, -1.0)  # seed 1, sigma 0.5: a case that raised before the fix
    told = 0
    while not t.done:
        xs = t.ask()
        t.tell([-abs(x[0] - 0.95) for x in xs])
        told += len(xs)
    assert "pycma_1d_error" in t.stop and "dimension needed" in t.stop["pycma_1d_error"]
    assert t.evaluations == told < 300 and t.remaining == 300 - told  # every evaluation counted, budget left unused
    assert t.best_fitness > -1.0 and t.best_fitness == -abs(t.best_x[0] - 0.95)  # the best candidate kept


def test_every_k_generations_by_hand():
    """every:2: a tuning after generations 2 and 4 (the initial one is generation 1), improvement or not."""
    script = [1, 2, 3, 4, 5] + [0] * 4 + [0] * 3 + [0] * 4 + [0] * 4 + [0] * 3 + [0] * 4
    out, _ = compiled_hand(script, Tuning(when="every:2", evals=3), max_evals=27)
    assert out.tuning == {"tunings": 2, "evaluations": 6, "improved": 0} and out.generations == 5
    (counted, _, _, _, record), es = reference_hand(script, Tuning(when="every:2", evals=3), max_evals=27)
    assert (counted, record, es.generation) == (27, out.tuning, 5)


SMALL = dict(task=make_task("canonical", goal=400), rows=4, cols=4, outputs=1, functions=("tanh",), max_evals=1200)
CONFIGS = {
    "improve, probability": RunConfig(**SMALL, mutation_mode="probability", tune_weights="cma", tune_evals=40),
    "every:3, count, sigma 0.6": RunConfig(
        **SMALL, tune_weights="cma", tune_when="every:3", tune_evals=25, tune_sigma=0.6
    ),
    "improve + self-adapted sigma + single": RunConfig(
        **SMALL,
        mutation_mode="single",
        weight_sigma=0.3,
        sigma_adaptation="lognormal",
        tune_weights="cma",
        tune_evals=30,
    ),
    "improve + growing size, paper task": RunConfig(
        **{**SMALL, "task": make_task("paper", goal=300)}, cols_start=1, grow_after=5, tune_weights="cma", tune_evals=30
    ),
}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_compiled_loop_equals_the_reference(name):
    tuned = 0
    for seed in (0, 1):
        a = run_evolution(CONFIGS[name], seed)
        same_run(a, run_evolution_reference(CONFIGS[name], seed))
        tuned += a.tuning["evaluations"]
    assert tuned > 0


def test_chunking_and_small_buffers_do_not_change_a_tuned_run(monkeypatch):
    cfg = CONFIGS["every:3, count, sigma 0.6"]
    whole = run_evolution(cfg, 2)
    monkeypatch.setattr(loop, "BUFFER", 1)
    monkeypatch.setattr(loop, "CHUNK_SECONDS", 1e-6)
    same_run(whole, run_evolution(cfg, 2))


def test_the_options_and_the_record_are_written_and_read_back(tmp_path):
    cfg = CONFIGS["improve, probability"]
    d = cfg.as_dict()
    assert (d["tune_weights"], d["tune_evals"]) == ("cma", 40) and "tune_when" not in d  # defaults not written
    assert RunConfig.from_dict(json.loads(json.dumps(d))) == cfg
    assert not any(k.startswith("tune") for k in RunConfig(**SMALL).as_dict())
    r = run_evolution(cfg, 0)
    assert r.as_dict()["tuning"] == r.tuning and r.tuning["tunings"] >= 1
    r.champion.save(tmp_path / "c.json")
    assert json.loads((tmp_path / "c.json").read_text())["tuning"] == r.tuning
    assert "tuning" not in run_evolution(RunConfig(**SMALL), 0).as_dict()


def test_the_options_reach_evolve_and_the_sweep(tmp_path):
    from analysis.cells import OPERATOR_COMBOS, ablation_cells
    from analysis.sweep import parse_combo

    cfg = make_config("cgpann", task=make_task(), tune_weights="cma", tune_when="every:4", tune_evals=50)
    assert cfg.tuning() == Tuning("cma", "every:4", 50, 0.2)
    with pytest.raises(MethodOptionError, match="--tune-weights does not apply to --method cma-es"):
        make_config("cma-es", task=make_task(), tune_weights="cma")
    name, ops = parse_combo("t=tune_weights:cma,tune_when:every:5,tune_evals:100")
    assert ops == {"tune_weights": "cma", "tune_when": "every:5", "tune_evals": 100}
    cells = {c.id: c for c in ablation_cells(combos={**OPERATOR_COMBOS, name: ops})}
    assert cells["AB-canonical-t"].config.tuning() == Tuning("cma", "every:5", 100, 0.2)
    assert cells["AB-canonical-cma300"].config.tuning() == Tuning("cma", "improve", 300, 0.3)


@pytest.mark.parametrize(
    ("kw", "message"),
    [
        ({"tune_weights": "cmaes"}, r"tune_weights \(--tune-weights\) must be one of \('none', 'cma'\); got 'cmaes'"),
        (
            {"tune_weights": "cma", "tune_when": "sometimes"},
            r"tune_when \(--tune-when\) must be 'improve' or 'every:K'",
        ),
        ({"tune_weights": "cma", "tune_when": "every:0"}, r"--tune-when.*got 'every:0'"),
        ({"tune_weights": "cma", "tune_when": "every:2.5"}, r"--tune-when.*got 'every:2.5'"),
        ({"tune_weights": "cma", "tune_evals": 0}, r"tune_evals \(--tune-evals\) must be an integer >= 1; got 0"),
        ({"tune_weights": "cma", "tune_evals": 2.5}, r"--tune-evals.*got 2.5"),
        ({"tune_weights": "cma", "tune_sigma": 0.0}, r"tune_sigma \(--tune-sigma\) must be a number in \(0, 2\]"),
        ({"tune_weights": "cma", "tune_sigma": 3}, r"--tune-sigma.*got 3"),
        ({"tune_weights": "cma", "tune_sigma": "0.2"}, r"--tune-sigma.*got '0.2'"),
        ({"tune_evals": 50}, r"tune_evals \(--tune-evals\) is for weight tuning: give tune_weights"),
        ({"tune_when": "every:3"}, r"tune_when \(--tune-when\) is for weight tuning"),
        ({"tune_weights": "cma", "method": "random-search"}, r"--tune-weights\) is for the cgpann method"),
        (
            {"tune_weights": "cma", "task": make_task(init="random", init_draw="evaluation")},
            r"--tune-weights\) needs a start fixed per run",
        ),
        ({"tune_weights": "cma", "task": make_task("gruau")}, r"tunes on decisions survived .*'damping'"),
    ],
)
def test_bad_values_are_named(kw, message):
    with pytest.raises(ValueError, match=message):
        CGPANNConfig(**kw)


def test_parse_when():
    assert parse_when("improve") == (True, 0) and parse_when("every:7") == (False, 7)
    with pytest.raises(ValueError, match="every:K"):
        parse_when("every:")


def test_evolve_refuses_a_bad_value_before_running(tmp_path, capsys):
    from cgpann import evolve

    out = tmp_path / "ev"
    with pytest.raises(SystemExit) as exc:
        evolve.main(["--tune-weights", "cma", "--tune-when", "often", "--runs", "1", "--out", str(out)])
    assert exc.value.code == 2 and "--tune-when" in capsys.readouterr().err
    assert not (out / "summary.json").exists()
