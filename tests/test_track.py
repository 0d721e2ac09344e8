"""Track pipeline: files, geometry, interpolation, coordinates, reference speed profile."""

import math
import unittest.mock

import jax
import jax.numpy as jnp
import jax.test_util
import numpy as np
import pytest

import diffveh
from diffveh.driving import centreline
from diffveh.driving import speed_profile as sp
from diffveh.driving import track as T
from diffveh.io import track_io

REQUIRED = ["Monza", "Spa", "Silverstone", "Hockenheim", "Budapest", "Catalunya"]


def circle_track(radius, n=200, clockwise=False, width=4.0, config=None):
    xy = centreline.circle_points(radius, n, clockwise=clockwise)
    cfg = T.TrackConfig() if config is None else config
    return centreline.process(xy, np.full(n, width), np.full(n, width), cfg, correct_widths=False)


#: Point counts and closed centreline lengths [m] (sum of the segment lengths, the closing
#: one included) of the shipped circuits' source files (the TUM racetrack database,
#: tracks/README.md), tabulated when they were imported, independently of diffveh's code:
#: the processed track must keep the file's length.
REFERENCE_LENGTHS_M = {
    "BrandsHatch": (781, 3904.5),
    "Budapest": (876, 4376.9),
    "Catalunya": (931, 4649.8),
    "Hockenheim": (914, 4569.2),
    "Monza": (1159, 5790.2),
    "Norisring": (460, 2295.8),
    "Silverstone": (1178, 5886.8),
    "Spa": (1401, 7000.1),
    "Spielberg": (864, 4315.4),
    "Zandvoort": (864, 4316.5),
}


# ------------------------------------------------------------------ shipped data


def test_shipped_tracks_include_required_circuits_and_thesis_course():
    names = track_io.shipped_tracks()
    for name in [*REQUIRED, "windsor_f463"]:
        assert name in names
    assert len(names) >= 11


#: Circuits whose length check runs in the fast tier: the thesis course and Monza, whose
#: processing programs the fast tier compiles anyway (test_api, the heading test); each other
#: circuit is a size bucket of its own (one processing program each), checked in the ci tier.
FAST_CIRCUITS = ("windsor_f463", "Monza")


@pytest.mark.parametrize(
    "name",
    [
        n if n in FAST_CIRCUITS else pytest.param(n, marks=pytest.mark.slow)
        for n in sorted(track_io.shipped_tracks())
    ],
)
def test_closed_length_matches_reference(name):
    """Processed closed length within 0.5 % of the reference polygon length."""
    track, raw = diffveh.load_track(name)
    if name == "windsor_f463":
        # not in the reference table: its own closed polygon (after closing the overlap)
        ref = centreline.polygon_length(raw.xy)
        assert 2400 < ref < 2600  # the thesis course is ~2.5 km
    else:
        n_points, ref = REFERENCE_LENGTHS_M[name]
        assert len(raw.xy) == n_points
    assert abs(float(track.length) / ref - 1.0) < 0.005
    # a simple closed loop turns by exactly one full turn
    assert abs(abs(float(track.turning)) - 2 * math.pi) < 1e-9
    assert np.all(np.isfinite(np.asarray(track.curvature)))
    assert float(jnp.min(track.w_left)) > 0 and float(jnp.min(track.w_right)) > 0


def test_windsor_course_closes_over_its_overlap():
    raw = track_io.read_track_csv(track_io.resolve_track("windsor_f463"))
    # the file's last point lies on the first segment again: it must be dropped
    assert len(raw.xy) == 501  # of the file's 502 rows
    np.testing.assert_allclose(raw.xy[-1], [-0.3969, 0.2097])
    assert raw.has_widths is False
    assert np.allclose(raw.w_left, track_io.DEFAULT_HALF_WIDTH_M)


# ------------------------------------------------------------------ geometry


# radii whose circles fall in size buckets the fast tier processes anyway: the smoothing
# test's 30 m arc, the 309 m stadium, test_simulate's 155 m ring, the thesis course
@pytest.mark.parametrize("radius", [30.0, 50.0, 155.0, 400.0])
@pytest.mark.parametrize("clockwise", [False, True])
def test_circle_curvature_is_one_over_r(radius, clockwise):
    trk = circle_track(radius, n=int(2 * math.pi * radius / 3.0), clockwise=clockwise)
    k = np.asarray(trk.curvature)
    expected = (-1.0 if clockwise else 1.0) / radius
    assert np.all(np.abs(k / expected - 1.0) < 0.005)
    assert float(trk.turning) == pytest.approx(math.copysign(2 * math.pi, expected))
    # uniform arc-length spacing
    d = np.hypot(np.diff(np.asarray(trk.x)), np.diff(np.asarray(trk.y)))
    assert np.allclose(d, float(trk.ds), rtol=1e-3)


def test_heading_is_unwrapped_and_consistent_with_curvature():
    track, _ = diffveh.load_track("Monza")
    h = np.asarray(track.heading)
    assert np.max(np.abs(np.diff(h))) < 0.2  # no 2 pi jumps
    # d(heading)/ds = curvature (central differences on the uniform grid)
    dh = (np.roll(h, -1) - np.roll(h, 1))[1:-1] / (2 * float(track.ds))
    k = np.asarray(track.curvature)[1:-1]
    assert np.max(np.abs(dh - k)) < 2e-3


def test_smoothing_removes_polygon_kinks_but_keeps_corners():
    """A 5 m polygon of a 30 m arc: raw resampling has kinks, processing gives ~1/R."""
    xy = centreline.circle_points(30.0, 38)  # ~5 m chords
    cfg = T.TrackConfig(smoothing_wavelength_m=0.0)
    rough = centreline.process(xy, np.full(38, 3.0), np.full(38, 3.0), cfg, correct_widths=False)
    smooth = centreline.process(xy, np.full(38, 3.0), np.full(38, 3.0), correct_widths=False)
    assert np.std(np.asarray(rough.curvature)) * 30 > 0.05  # unsmoothed: spiky
    assert np.std(np.asarray(smooth.curvature)) * 30 < 0.005
    assert float(jnp.mean(smooth.curvature)) * 30 == pytest.approx(1.0, rel=0.01)


def test_interpolation_is_periodic_and_exact_at_samples():
    track, _ = diffveh.load_track("Budapest")
    s = track.s[::97]
    tp = T.interpolate(track, s)
    np.testing.assert_allclose(tp.x, track.x[::97], atol=1e-9)
    np.testing.assert_allclose(tp.curvature, track.curvature[::97], atol=1e-12)
    shifted = T.interpolate(track, s + track.length)
    np.testing.assert_allclose(shifted.x, tp.x, atol=1e-8)
    np.testing.assert_allclose(shifted.heading - tp.heading, float(track.turning), atol=1e-8)
    # continuity across the start line
    eps = 1e-6
    a = T.interpolate(track, jnp.array([track.length - eps]))
    b = T.interpolate(track, jnp.array([eps]))
    assert abs(float(a.x[0] - b.x[0])) < 1e-4
    assert abs(float(a.heading[0] - b.heading[0]) - float(track.turning)) < 1e-4


def test_interpolation_gradient_matches_finite_difference():
    track, _ = diffveh.load_track("Catalunya")

    def f(s):
        tp = T.interpolate(track, s)
        return tp.x * tp.curvature + tp.heading

    for s0 in [10.3, 1234.56, float(track.length) - 0.4]:
        jax.test_util.check_grads(f, (jnp.asarray(s0),), order=1, modes=("fwd", "rev"))


def test_world_track_round_trip_and_left_is_positive():
    track, _ = diffveh.load_track("Monza")  # a bucket the tier processes anyway
    rng = np.random.default_rng(0)
    s = jnp.asarray(rng.uniform(0, float(track.length), 50))
    n = jnp.asarray(rng.uniform(-4.0, 4.0, 50))
    x, y = T.to_world(track, s, n)
    s2, n2 = T.to_track(track, x, y)
    ds = (np.asarray(s2) - np.asarray(s) + float(track.length) / 2) % float(track.length)
    np.testing.assert_allclose(ds - float(track.length) / 2, 0.0, atol=1e-6)
    np.testing.assert_allclose(n2, n, atol=1e-6)
    # left of a counter-clockwise circle = towards its centre
    trk = circle_track(50.0)
    _, n_c = T.to_track(trk, jnp.array([0.0 + 48.0]), jnp.array([0.0]))
    assert float(n_c[0]) == pytest.approx(2.0, abs=0.01)  # 200-gon: radius 49.996


def test_to_track_is_differentiable():
    track, _ = diffveh.load_track("Monza")
    x0, y0 = T.to_world(track, jnp.asarray(500.0), jnp.asarray(1.0))

    @jax.jit  # one program per derivative mode, not each projection pass op by op
    def n_of(x):
        return T.to_track(track, x, y0)[1]

    jax.test_util.check_grads(n_of, (x0,), order=1, modes=("fwd", "rev"))


# ------------------------------------------------------------------ speed profile


def test_speed_profile_on_circle_is_lateral_limit():
    trk = circle_track(155.0)  # test_simulate's ring's size bucket (one processing program)
    limits = sp.SpeedProfileParams(a_lat_max=8.0)
    v = sp.speed_profile(trk, limits)
    # the passes' smooth minimum settles EPS_V^2 / (4 eps) below the cap, where eps = ds a / v
    # is the braking pass's gain per sample, a relative gap EPS_V^2 / (4 ds a) whatever the
    # speed: finer samples sit a little lower (measured 0.96e-3 at ds = 1.0 m, 1.01e-3 at
    # 0.935 m, 1.03e-3 at the finest bucket spacing 0.90 m)
    np.testing.assert_allclose(v, math.sqrt(8.0 * 155.0), rtol=1.1e-3)


def test_speed_profile_respects_limits_on_real_track():
    track, _ = diffveh.load_track("Monza")
    p = sp.SpeedProfileParams(a_lat_max=9.0, a_brake_max=8.0, a_drive_max=4.0, v_max=60.0)
    v = np.asarray(sp.speed_profile(track, p))
    k = np.abs(np.asarray(track.curvature))
    ds = float(track.ds)
    assert v.max() <= 60.0 + 1e-9
    assert np.all(v**2 * k <= 9.0 * (1 + 1e-3))
    dv2 = (np.roll(v, -1) ** 2 - v**2) / (2 * ds)  # periodic: includes the start line
    assert dv2.max() <= 4.0 * (1 + 1e-3)
    assert dv2.min() >= -8.0 * (1 + 1e-3)
    # braking actually happens (the profile is not just the lateral limit)
    assert dv2.min() < -7.0
    t = float(sp.profile_lap_time(track, jnp.asarray(v)))
    assert 5790 / 60.0 < t < 5790 / 15.0


def test_friction_ellipse_makes_profile_slower_than_without():
    track, _ = diffveh.load_track("Budapest")
    v = sp.speed_profile(track, sp.SpeedProfileParams())
    # independent limits: the same passes with the full longitudinal limit everywhere
    lat = np.asarray(sp.lateral_limit(track, sp.SpeedProfileParams()))
    ds = float(track.ds)
    vb = np.concatenate([lat, lat])
    for i in range(len(vb) - 2, -1, -1):
        vb[i] = min(vb[i], math.sqrt(vb[i + 1] ** 2 + 2 * ds * 7.0))
    vb = vb[: len(lat)]
    vf = np.concatenate([vb, vb])
    for i in range(1, len(vf)):
        vf[i] = min(vf[i], math.sqrt(vf[i - 1] ** 2 + 2 * ds * 3.0))
    vf = vf[len(lat) :]
    assert np.all(np.asarray(v) <= vf + 0.02)
    assert float(sp.profile_lap_time(track, v)) > float(np.sum(ds / vf))


@pytest.mark.parametrize("field", ["a_lat_max", "a_brake_max", "a_drive_max", "v_max"])
def test_profile_lap_time_gradient_matches_central_differences(field):
    track, _ = diffveh.load_track("windsor_f463")
    base = sp.SpeedProfileParams(a_lat_max=7.0, a_brake_max=6.0, a_drive_max=3.0, v_max=40.0)

    def lap_time(value):
        p = sp.SpeedProfileParams(**{**vars(base), field: value})
        return sp.profile_lap_time(track, sp.speed_profile(track, p))

    x0 = float(getattr(base, field))
    g = float(jax.grad(lap_time)(jnp.asarray(x0)))
    h = 1e-6 * x0
    fd = (float(lap_time(jnp.asarray(x0 + h))) - float(lap_time(jnp.asarray(x0 - h)))) / (2 * h)
    assert g < 0  # a higher limit never makes the reference lap slower
    assert g == pytest.approx(fd, rel=1e-4)


def test_speed_profile_jits_once_per_track_and_vmaps():
    track, _ = diffveh.load_track("Norisring")
    traces = []  # one entry per trace: a new program would need a new trace

    def lap_time(p):
        traces.append(1)
        return sp.profile_lap_time(track, sp.speed_profile(track, p))

    f = jax.jit(lap_time)
    t1 = f(sp.SpeedProfileParams(a_lat_max=7.0))
    t2 = f(sp.SpeedProfileParams(a_lat_max=9.0))
    assert len(traces) == 1
    assert float(t2) < float(t1)
    batch = sp.SpeedProfileParams(
        a_lat_max=jnp.array([7.0, 9.0]),
        a_brake_max=jnp.full(2, 7.0),
        a_drive_max=jnp.full(2, 3.0),
        v_max=jnp.full(2, 50.0),
    )
    tb = jax.vmap(f)(batch)
    np.testing.assert_allclose(tb, [t1, t2], rtol=1e-12)


def test_speed_limits_out_of_range_rejected():
    with pytest.raises(ValueError, match="a_lat_max"):
        sp.validate(sp.SpeedProfileParams(a_lat_max=-1.0))


# ------------------------------------------------------------------ bad input


def _write(tmp_path, text, name="t.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def _ring(n=40, r=60.0, cols=4):
    xy = centreline.circle_points(r, n)
    rows = []
    for x, y in xy:
        rows.append(",".join([f"{x:.4f}", f"{y:.4f}", "5.0", "5.0"][:cols]))
    return rows


def test_any_csv_path_loads_both_layouts(tmp_path):
    p4 = _write(tmp_path, "# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(_ring()), "a.csv")
    p3 = _write(tmp_path, "# x_m,y_m,z_m\n" + "\n".join(r + ",0" for r in _ring(cols=2)), "b.csv")
    p_semi = _write(tmp_path, "\n".join(r.replace(",", ";") for r in _ring()), "c.csv")
    for p in (p4, p3, p_semi):
        trk, _ = diffveh.load_track(str(p))
        assert float(trk.length) == pytest.approx(2 * math.pi * 60.0, rel=0.005)
    assert track_io.read_track_csv(p3).has_widths is False


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty"),
        ("# only a comment\n", "empty"),
        ("1,2,3,4,5\n" * 30, "5 columns"),
        ("1\n" * 30, "1 columns"),
        ("1,2,3,4\n1,2,3\n", "line 2: 3 columns"),
    ],
)
def test_malformed_track_files_rejected(tmp_path, text, match):
    p = _write(tmp_path, text)
    with pytest.raises(track_io.TrackFileError, match=match) as err:
        track_io.read_track_csv(p)
    assert str(p) in str(err.value)


def test_missing_file_rejected(tmp_path):
    with pytest.raises(track_io.TrackFileError, match="not found"):
        track_io.read_track_csv(tmp_path / "nope.csv")
    with pytest.raises(track_io.TrackFileError, match="not found"):
        track_io.resolve_track(str(tmp_path / "nope.csv"))
    with pytest.raises(track_io.TrackFileError, match="shipped tracks"):
        track_io.resolve_track("Monzza")


def test_non_numeric_and_non_finite_rejected(tmp_path):
    rows = _ring()
    rows[5] = "1.0,abc,5,5"
    with pytest.raises(track_io.TrackFileError, match=r"line 6, column 2: 'abc' is not a number"):
        track_io.read_track_csv(_write(tmp_path, "\n".join(rows)))
    rows = _ring()
    rows[7] = "nan,1.0,5,5"
    with pytest.raises(track_io.TrackFileError, match=r"line 8, column 1.*not a finite"):
        track_io.read_track_csv(_write(tmp_path, "\n".join(rows)))
    rows = _ring()
    rows[3] = rows[3].rsplit(",", 1)[0] + ",-1"
    with pytest.raises(track_io.TrackFileError, match=r"track widths .* must lie in"):
        track_io.read_track_csv(_write(tmp_path, "\n".join(rows)))


def test_too_few_points_rejected(tmp_path):
    with pytest.raises(track_io.TrackFileError, match="at least 20"):
        track_io.read_track_csv(_write(tmp_path, "\n".join(_ring(n=12))))


def test_duplicate_consecutive_points_rejected(tmp_path):
    rows = _ring()
    rows.insert(10, rows[9])
    with pytest.raises(track_io.TrackFileError, match="lines 10 and 11: duplicate"):
        track_io.read_track_csv(_write(tmp_path, "\n".join(rows)))


def test_explicitly_closed_file_accepted(tmp_path):
    rows = _ring()
    raw = track_io.read_track_csv(_write(tmp_path, "\n".join([*rows, rows[0]])))
    assert len(raw.xy) == 40


def test_self_intersecting_track_rejected(tmp_path):
    t = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    xy = np.stack([100 * np.sin(t), 50 * np.sin(2 * t)], axis=1)  # a figure eight
    text = "\n".join(f"{x:.3f},{y:.3f},4,4" for x, y in xy)
    with pytest.raises(track_io.TrackFileError, match="intersects itself"):
        track_io.read_track_csv(_write(tmp_path, text))


def test_processing_at_the_brief_compile_level_equals_the_default_level():
    """Track processing compiles with XLA's backend optimisation level 0
    (xla.BRIEF_PROGRAM_OPTIONS, half the compilation): the same track as the default level's
    program to rounding, on a shipped circuit with measured widths."""
    from diffveh.io import track_io

    raw = track_io.read_track_csv(track_io.resolve_track("windsor_f463"))
    brief = centreline.process(raw.xy, raw.w_right, raw.w_left, correct_widths=True)
    default_level = jax.jit(centreline._process.__wrapped__, static_argnames=("m", "oversample"))
    with unittest.mock.patch.object(centreline, "_process", default_level):
        full = centreline.process(raw.xy, raw.w_right, raw.w_left, correct_widths=True)
    for name in ("x", "y", "heading", "curvature", "w_left", "w_right", "s"):
        a, b = np.asarray(getattr(brief, name)), np.asarray(getattr(full, name))
        scale = max(float(np.max(np.abs(b))), 1e-300)
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * scale, err_msg=name)
    assert float(brief.length) == pytest.approx(float(full.length), rel=1e-13)
