"""Design search as a public API (fishjax.fish_problem) and the answer a run returns
(RunResult.X / F / G / CV / front / best_design), checked against direct swims and pymoo."""
import jax
import numpy as np
import pytest

import fishjax as fj
import fishjax.search as fs

SPACE = fj.GeneSpace.create({"modulus": (0.2e9, 8e9, {"scale": "log", "unit": "Pa"}),
                             "frequency": (0.6, 2.0, "Hz")})
SWIM = dict(duration=2.0, window_start=1.0)


def design(p):
    """Genes -> the 3-segment servo prototype with that fin, swum at 30 deg."""
    return fj.robots.servo_prototype(n_segments=3, modulus=p["modulus"]), fj.Sinusoid(
        amplitude=fj.units.deg(30), frequency=p["frequency"])


def test_de_on_a_fish_returns_its_best_design_in_units_and_its_own_speed():
    problem = fj.fish_problem(design, SPACE, "speed", **SWIM)
    res = fs.run(fs.DE(6, SPACE.size), problem, jax.random.key(0), 3, num_replicates=2, progress=False)
    assert res.X.shape == (2, 2) and res.F.shape == (2, 1) and res.G.shape == (2, 0) and res.CV.shape == (2,)
    # X is the best genome decoded into the genes' units (Pa, Hz), inside the bounds
    np.testing.assert_allclose(res.X, np.asarray(SPACE.values(res.state.best_genome)), rtol=1e-6)
    assert np.all((res.X[:, 0] >= 0.2e9) & (res.X[:, 0] <= 8e9) & (res.X[:, 1] >= 0.6) & (res.X[:, 1] <= 2.0))
    # F is that design's speed: a direct swim of X, by hand, gives the same number
    direct = fj.evaluate(*design({"modulus": res.X[:, 0], "frequency": res.X[:, 1]}), SWIM["duration"],
                         window_start=SWIM["window_start"], max_dt=1e-3)
    np.testing.assert_allclose(res.F[:, 0], np.asarray(direct["speed"]), rtol=1e-4)
    # the best replicate is the one with the highest speed; best_design names genes
    assert res.best_replicate == int(np.argmax(res.F[:, 0]))
    best = res.best_design()
    assert set(best) == {"modulus", "frequency"} and best["modulus"] == pytest.approx(res.X[res.best_replicate, 0])
    text = SPACE.format(res.X[res.best_replicate])
    assert "Pa" in text and "Hz" in text and "modulus" in text
    # and the best ever recorded is what the curves say
    np.testing.assert_allclose(res.F[:, 0], np.nanmax(res.best[:, :, 0], axis=0), rtol=1e-6)


def test_a_constrained_two_objective_fish_search_gives_a_feasible_nondominated_front():
    cap = 6e-4  # W
    problem = fj.fish_problem(design, SPACE, ["speed", "actuator_power"], maximize=(True, False),
                              constraints=[("actuator_power", "<=", cap)], **SWIM)
    res = fs.run(fs.NSGA2(8, SPACE.size, 2), problem, jax.random.key(1), 3, progress=False)
    front = res.front(0)
    assert isinstance(res.X, tuple) and len(res.X) == 1 and len(front) >= 1
    assert front.F.shape == (len(front), 2) and front.G.shape == (len(front), 1)
    # G is the power constraint of exactly these designs: power - cap, in W
    np.testing.assert_allclose(front.G[:, 0], front.F[:, 1] - cap, rtol=1e-5, atol=1e-9)
    assert np.all(front.CV == np.maximum(front.G[:, 0], 0.0))
    # non-dominated among themselves (speed up, power down)
    for i in range(len(front)):
        better = (front.F[:, 0] >= front.F[i, 0]) & (front.F[:, 1] <= front.F[i, 1])
        strictly = (front.F[:, 0] > front.F[i, 0]) | (front.F[:, 1] < front.F[i, 1])
        assert not np.any(better & strictly)
    assert front.as_dicts()[0].keys() == {"modulus", "frequency"}


def test_the_front_and_its_answer_agree_with_pymoo_on_bnh():
    """A shared problem (Binh & Korn): our front is pymoo's non-dominated feasible set of our
    final population, and X / F / G are what pymoo's BNH computes at X."""
    from pymoo.problems import get_problem
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    problem, ref = fs.bnh(), get_problem("bnh")
    res = fs.run_scan(fs.NSGA2(40, 2), problem, jax.random.key(3), 30)
    front = res.front(0)
    F, G = ref.evaluate(front.X, return_values_of=["F", "G"])
    np.testing.assert_allclose(front.F, F, rtol=1e-4)
    np.testing.assert_allclose(front.G, G, rtol=1e-4, atol=1e-5)
    pop_f = np.asarray(problem.from_minimization(res.state.fitness[0]))
    feasible = np.asarray(res.state.cv[0]) <= 0
    first = NonDominatedSorting().do(pop_f[feasible], only_non_dominated_front=True)
    expected = {tuple(row) for row in np.round(pop_f[feasible][first], 5)}
    assert {tuple(row) for row in np.round(front.F, 5)} == expected


def test_a_single_objective_answer_matches_the_known_optimum():
    res = fs.run_scan(fs.DE(30, 4), fs.sphere(4), jax.random.key(0), 200, 2)
    assert res.X.shape == (2, 4)
    np.testing.assert_allclose(res.F[:, 0], np.sum(res.X**2, axis=1), rtol=1e-3, atol=1e-9)
    assert np.all(np.abs(res.X) < 1e-2)  # the sphere's optimum is 0


@pytest.mark.parametrize("make", [lambda d: fs.GA(20, d), lambda d: fs.HillClimber(4, d),
                                  lambda d: fs.EvosaxStrategy("SimpleES", 16, d)], ids=["GA", "HillClimber", "evosax"])
def test_every_single_objective_search_returns_its_answer(make):
    try:
        algo = make(3)
    except ImportError as e:  # evosax is an extra
        pytest.skip(str(e))
    problem = fs.sphere(3)
    res = fs.run_scan(algo, problem, jax.random.key(2), 20, 2)
    assert res.X.shape == (2, 3) and res.F.shape == (2, 1) and res.CV.shape == (2,)
    np.testing.assert_allclose(res.F[:, 0], np.sum(res.X**2, axis=1), rtol=1e-4, atol=1e-7)
    # the answer is the best the run recorded: no member of any generation beats it
    np.testing.assert_allclose(res.F[:, 0], np.min(res.best[:, :, 0], axis=0), rtol=1e-6)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match="'sped' is not a metric of fishjax.evaluate; metrics: speed, "):
        fj.fish_problem(design, SPACE, "sped", duration=1.0)
    with pytest.raises(ValueError, match="constraint 0 must be"):
        fj.fish_problem(design, SPACE, constraints=[("speed", "<", 1.0)], duration=1.0)
    with pytest.raises(ValueError, match="space must be a fishjax.GeneSpace"):
        fj.fish_problem(design, {"modulus": (1, 2)}, duration=1.0)
    with pytest.raises(ValueError, match="unit must be a string"):
        fj.GeneSpace.create({"a": (0, 1, {"unit": 3})})
    with pytest.raises(ValueError, match="lower and upper must stay 0 and 1"):
        fs.Problem("p", 2, lambda x: x[:, 0], lower=-1.0, space=SPACE)
    res = fs.run_scan(fs.DE(8, 2), fs.sphere(2), jax.random.key(0), 2)
    with pytest.raises(ValueError, match=r"replicate must lie in \[0, 0\]"):
        res.front(1)
    with pytest.raises(ValueError, match="key must be a jax.random.key"):
        fs.run_scan(fs.DE(8, 2), fs.sphere(2), 0, 2)
    # swim settings and constraint triples are checked when the problem is made, not mid-run
    with pytest.raises(ValueError, match="duration must be a positive finite number of seconds"):
        fj.fish_problem(design, SPACE, duration=-1.0)
    with pytest.raises(ValueError, match=r"window_start must lie in \[0, duration = 1\) s"):
        fj.fish_problem(design, SPACE, duration=1.0, window_start=3.0)
    with pytest.raises(ValueError, match="constraint 0 must be .measure, '<=' or '>=', bound."):
        fj.fish_problem(design, SPACE, constraints=("actuator_power", "<", 1e-3), duration=1.0)
    with pytest.raises(ValueError, match="constraint 0: the bound must be a number"):
        fj.fish_problem(design, SPACE, constraints=[("actuator_power", "<=", "1mW")], duration=1.0)
    with pytest.raises(ValueError, match=r"gene names must be unique, got \['a'\]"):
        fj.GeneSpace((fj.Gene("a", 0, 1), fj.Gene("a", 0, 2)))
    with pytest.raises(ValueError, match="bounds must be finite"):
        fj.GeneSpace.create({"a": (0, float("inf"))})
    with pytest.raises(ValueError, match=r"gene 'a': unknown options \['scal'\]"):
        fj.GeneSpace.create({"a": (1, 2, {"scal": "log"})})


@pytest.mark.slow  # the fast tier (-m 'not slow') leaves it out
def test_the_readme_own_fish_example_runs_and_prints_its_design_in_units(tmp_path, monkeypatch, capsys):
    """The README's 'Search your own fish' code, as written: it prints the best design in Pa
    and Hz and a speed, and writes its two figures."""
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("## Search your own fish", 1)[1].split("\n## ", 1)[0]
    blocks = [b.split("```", 1)[0] for b in section.split("```python\n")[1:]]
    assert len(blocks) == 2
    monkeypatch.chdir(tmp_path)
    env: dict = {}
    for code in blocks:
        exec(compile(code, "README.md", "exec"), env)
    out = capsys.readouterr().out
    assert "modulus" in out and " Pa" in out and " Hz" in out and "cm/s" in out
    assert (tmp_path / "de_speed.png").stat().st_size > 0 and (tmp_path / "speed_vs_power.png").stat().st_size > 0
    front = env["front"].front(0)
    assert len(front) >= 1 and np.all(front.G[:, 0] <= 0)  # the power cap holds on the front
