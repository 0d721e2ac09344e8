"""The driver's noise (docs/driver.md, "Noise"): the process's statistics against the
Ornstein-Uhlenbeck law it discretises, where it enters the laws, its seeds, its input checks,
and a batch over seeds on the stadium (the shared 8-lap program of ``stadium_sweep``)."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import diffveh
from diffveh.driving import driver as drv
from diffveh.io import driver_io
from diffveh.sim import batch


@pytest.fixture(scope="module")
def car():
    return diffveh.get_preset("default")


def _noisy(car, **kw):
    return drv.make_driver(car, **{"steer_noise_rad": 0.004, "pedal_noise": 0.05, **kw})


@pytest.mark.parametrize("tau", [0.05, 0.1, 0.5])
def test_noise_is_a_unit_ornstein_uhlenbeck_process(car, tau):
    """Stationary unit variance from the first knot, lag autocorrelation exp(-lag / T) (the
    OU process's), both columns, independent columns. Bounds: 4 standard errors of the
    estimates over 2000 s of noise (tau / 2000 s of independent samples)."""
    n = 200_001
    x = np.asarray(drv.noise_sequence(_noisy(car, noise_time_s=tau), n))
    assert x.shape == (n, 2) and x.dtype == np.float64
    n_eff = n * drv.NOISE_KNOT_S / (2.0 * tau)  # independent samples of the variance
    for col in x.T:
        assert col.mean() == pytest.approx(0.0, abs=4.0 / math.sqrt(n_eff))
        assert col.var() == pytest.approx(1.0, abs=4.0 * math.sqrt(2.0 / n_eff))
        for lag_s in (tau / 2.0, tau, 2.0 * tau):
            k = round(lag_s / drv.NOISE_KNOT_S)
            rho = np.corrcoef(col[:-k], col[k:])[0, 1]
            expect = math.exp(-k * drv.NOISE_KNOT_S / tau)
            assert rho == pytest.approx(expect, abs=4.0 / math.sqrt(n_eff))
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 4.0 / math.sqrt(n_eff)
    # stationary from the start: the first knots of many seeds have unit variance
    firsts = jax.vmap(lambda s: drv.noise_sequence(_noisy(car, noise_seed=s), 3)[0])(
        jnp.arange(4000.0)
    )
    tol = 4.0 * math.sqrt(2.0 / 4000)
    assert np.asarray(firsts).var(axis=0) == pytest.approx([1.0, 1.0], abs=tol)


def test_seeds_are_reproducible_and_independent(car):
    a = drv.noise_sequence(_noisy(car, noise_seed=5.0), 50_000)
    b = drv.noise_sequence(_noisy(car, noise_seed=5.0, steer_noise_rad=0.001, kp=3.0), 50_000)
    c = drv.noise_sequence(_noisy(car, noise_seed=6.0), 50_000)
    np.testing.assert_array_equal(a, b)  # the seed alone picks the realisation
    n_eff = 50_000 * drv.NOISE_KNOT_S / (2.0 * drv.DEFAULT_NOISE_TIME_S)
    assert abs(np.corrcoef(a[:, 0], c[:, 0])[0, 1]) < 4.0 / math.sqrt(n_eff)
    # float32, as a sweep runs it: the same draws (drawn in float32 either way)
    a32 = drv.noise_sequence(
        jax.tree_util.tree_map(lambda v: jnp.asarray(v, jnp.float32), _noisy(car, noise_seed=5.0)),
        50_000,
    )
    assert a32.dtype == jnp.float32
    np.testing.assert_allclose(a32, a, atol=1e-4)


def test_noise_at_interpolates_between_knots(car):
    seq = drv.noise_sequence(_noisy(car), 11)
    k = drv.NOISE_KNOT_S
    np.testing.assert_allclose(drv.noise_at(seq, 3 * k), seq[3], atol=1e-12)
    np.testing.assert_allclose(drv.noise_at(seq, 3.25 * k), 0.75 * seq[3] + 0.25 * seq[4])
    np.testing.assert_allclose(drv.noise_at(seq, 1e6), seq[-1], atol=1e-12)  # held at the end
    assert drv.noise_knots(1.0) == 102  # 100 intervals of 10 ms and both ends, plus one


def test_noise_enters_the_laws_inside_their_limits(car):
    """Steering: the command is ``max_steer tanh((delta + noise) / max_steer)``; pedal:
    inside the preview law's tanh and the feed-forward law's smooth clip."""
    d = drv.make_driver(car)
    model = drv.internal_model(car)
    args = (0.3, 0.02, 25.0, 0.2, 0.01)  # d, dpsi, u, r, kappa_target
    clean = drv.lateral_control(d, model, *args)
    noisy = drv.lateral_control(d, model, *args, 0.003)
    delta = d.max_steer * jnp.arctanh(clean / d.max_steer)
    assert float(noisy) == pytest.approx(
        float(d.max_steer * jnp.tanh((delta + 0.003) / d.max_steer)), rel=1e-12
    )
    # at full lock a noisy driver still cannot steer beyond it
    near = drv.lateral_control(d, model, -3.0, 0.0, 25.0, 0.0, 0.05)
    near_noisy = drv.lateral_control(d, model, -3.0, 0.0, 25.0, 0.0, 0.05, 0.05)
    assert 0.9 * d.max_steer < near < near_noisy < d.max_steer
    assert near_noisy - near < 0.5 * 0.05  # compressed by the limit
    assert float(drv.longitudinal_control(d, 30.0, 25.0, 0.1)) == pytest.approx(
        math.tanh(0.2 * 125.0 + 0.1)
    )
    assert float(drv.longitudinal_control(d, 25.0, 25.0, 0.1)) == pytest.approx(math.tanh(0.1))

    def ff(noise):
        # 1000 kg at 20 m/s asked for 1 m/s^2: 1000 N + 300 N of resistance over 5000 N
        pedal = drv.feedforward_pedal(d, 1000.0, 20.0, 1.0, 20.0, 300.0, 5000.0, 9000.0, noise)
        return float(pedal)

    assert ff(0.05) - ff(0.0) == pytest.approx(0.05, rel=1e-3)  # 0.26 of travel: unclipped
    assert ff(5.0) < 1.0  # the pedal's limit holds


def test_profiles_noise_grows_with_inexperience(car):
    levels = [
        (float(p.steer_noise_rad), float(p.pedal_noise))
        for p in (drv.make_driver(car, profile=n) for n in drv.HUMAN_PROFILES)
    ]
    assert levels[0] == (0.0, 0.0)  # the machine has none
    assert levels == sorted(levels) and len(set(levels)) == 4
    for name in ("limit", "thesis-1.0"):
        p = drv.make_driver(car, profile=name)
        assert float(p.steer_noise_rad) == float(p.pedal_noise) == 0.0


def test_bad_noise_settings_are_rejected(car, tmp_path):
    with pytest.raises(ValueError, match=r"noise_seed = 1\.5 is not a whole number"):
        drv.validate(_noisy(car, noise_seed=1.5))
    with pytest.raises(ValueError, match=r"noise_time_s = 0\.01 is outside"):
        drv.validate(_noisy(car, noise_time_s=0.01))
    p = tmp_path / "d.toml"
    p.write_text("noise_seed = 2.5\n")
    with pytest.raises(ValueError, match=r"d.toml: key 'noise_seed': expected a whole number"):
        driver_io.load_driver_toml(p, car)
    p.write_text("steer_noise_deg = 5.0\n")
    with pytest.raises(ValueError, match=r"key 'steer_noise_deg': expected a number in \[0, 2.86"):
        driver_io.load_driver_toml(p, car)
    p.write_text("steer_noise_deg = 0.1\nnoise_seed = 7\n")
    d = driver_io.load_driver_toml(p, car)
    assert float(d.steer_noise_rad) == pytest.approx(math.radians(0.1))
    assert float(d.noise_seed) == 7.0
    with pytest.raises(ValueError, match="--seeds: the driver has no noise"):
        batch.seed_grid({}, 4, drv.make_driver(car))
    with pytest.raises(ValueError, match=r"--seeds 0: expected a whole number in \[1, 1000\]"):
        batch.seed_grid({}, 0, _noisy(car))
    with pytest.raises(ValueError, match="noise_seed is swept by --param as well"):
        batch.seed_grid({"noise_seed": [1.0]}, 2, _noisy(car))


def test_a_batch_over_seeds(default_car, stadium):
    """Eight laps on the stadium (the 8-lap program of ``stadium_sweep``): four seeds without
    noise are one lap to the last bit; four with 4 mrad of steering noise differ from each
    other, each lap's steer differs from the noise-free one by the order of the noise, and
    the noise costs tracking on average."""
    grid = {"steer_noise_rad": [0.0, 0.004], "noise_seed": [0.0, 1.0, 2.0, 3.0]}
    rows, res = batch.sweep(
        stadium,
        default_car,
        grid,
        [1.0],
        diffveh.SpeedProfileParams(),
        diffveh.SimConfig(),
        return_result=True,
    )
    lap = np.asarray(res.summary.lap_time)
    rms = np.asarray(res.summary.rms_offset)
    assert all(r["valid"] for r in rows)
    # without noise the seed changes nothing, to the last bit
    assert len(set(lap[:4])) == 1 and len(set(rms[:4])) == 1
    assert len(set(lap[4:])) == 4
    assert rms[4:].mean() > rms[0]
    steer = np.asarray(res.history.steer)
    active = np.asarray(res.history.active)
    m = active[0] & active[4:].all(axis=0)
    diff = np.sqrt(np.mean((steer[4:, m] - steer[0, m]) ** 2, axis=1))
    assert np.all((diff > 0.2 * 0.004) & (diff < 3.0 * 0.004)), diff
    setups = batch.seed_statistics(rows, list(grid))
    assert [s["steer_noise_rad"] for s in setups] == [0.0, 0.004]
    assert [s["p_valid"] for s in setups] == [1.0, 1.0]
    assert setups[0]["cost_p90"] == pytest.approx(setups[0]["cost_mean"])
    assert setups[1]["cost_mean"] == pytest.approx(np.mean([r["cost"] for r in rows[4:]]), abs=1e-3)
    # every lap valid: the ranking cost is the lap time + 10 s/m RMS offset, lap by lap
    for r in rows:
        assert r["rank_cost"] == pytest.approx(r["lap_time_s"] + 10.0 * r["rms_offset_m"], abs=2e-3)
    rank = [r["rank_cost"] for r in rows[4:]]
    assert setups[1]["rank_cost_mean"] == pytest.approx(np.mean(rank), abs=1e-3)


def test_cli_seeds_needs_a_driver_with_noise(capsys):
    from diffveh.cli import main

    assert main(["sweep", "--track", "windsor_f463", "--seeds", "4"]) == 2
    assert "--seeds: the driver has no noise" in capsys.readouterr().err
    argv = ["sweep", "--track", "windsor_f463", "--driver", "novice", "--seeds", "0"]
    assert main(argv) == 2
    assert "--seeds 0: expected a whole number" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_sweep_seeds_end_to_end(tmp_path, capsys, stadium_csv):
    """``diffveh sweep --seeds 2`` on a stadium file: 2 setups x 2 seeds (the 4-lap program
    of test_optimise's end-to-end sweep), strict JSON with one object per setup."""
    import json

    from diffveh.cli import main

    argv = ["sweep", "--track", str(stadium_csv), "--driver", "novice", "--param",
            "roll_front_share=0.4:0.6:2", "--seeds", "2", "--v-max", "30", "--json",
            "--plot", str(tmp_path / "seeds.png")]  # fmt: skip
    assert main(argv) == 0
    setups = json.loads(capsys.readouterr().out, parse_constant=lambda c: 1 / 0)
    assert [s["roll_front_share"] for s in setups] == [0.4, 0.6]
    for s in setups:
        assert s["seeds"] == 2 and [r["noise_seed"] for r in s["laps"]] == [0.0, 1.0]
        assert s["p_valid"] == sum(r["valid"] for r in s["laps"]) / 2
        costs = [r["cost"] for r in s["laps"]]
        assert s["cost_mean"] == pytest.approx(np.mean(costs), abs=1e-3)
        assert min(costs) <= s["cost_p90"] <= max(costs)
        assert costs[0] != costs[1]  # two realisations of the novice's noise
        rank = [r["rank_cost"] for r in s["laps"]]
        assert s["rank_cost_mean"] == pytest.approx(np.mean(rank), abs=1e-3)
        assert min(rank) <= s["rank_cost_p90"] <= max(rank)
    assert (tmp_path / "seeds.png").stat().st_size > 0
