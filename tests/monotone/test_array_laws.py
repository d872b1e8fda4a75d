"""Laws whose parameters vary along the string at the cost of one law (issue 25, item 1): laws with
array parameters (one value per entry), the grouping of a family of one class into one such law
(monotone.laws.batch_laws), and the banded inclusion evaluating it as one group, against the
entries' own scalar laws and against the per-law path."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from monotone.solvers.banded import BandedInclusion
from monotone.laws import Coulomb, DeadZone, Relay, Saturation, Zero, Nemytskii, batch_laws, check_step
from monotone.operators import Space
from drill.model.friction import ArctanFriction, LinearDrop, RegularisedCoulomb, Stribeck


class _Solo(Coulomb):
    """Coulomb without its own ``_params``: never merged, one group per object (the per-law path)."""


def _arrays(seed, n):
    rng = np.random.default_rng(seed)
    return rng, rng.uniform(0.0, 2.0, n), rng.uniform(0.0, 1.0, n) * (rng.uniform(size=n) < 0.5)


@settings(deadline=None, max_examples=60)
@given(seed=st.integers(0, 2**31), n=st.integers(1, 40), lam=st.floats(1e-3, 1e3))
def test_array_resolvents_firmly_nonexpansive_and_equal_to_the_entries_laws(seed, n, lam):
    """Per node, J = (I + λF_i)⁻¹ of the array laws is firmly nonexpansive,
    (Jx − Jy)(x − y) >= (Jx − Jy)², and equals the resolvent of the entry's own scalar law."""
    rng, level, visc = _arrays(seed, n)
    mu_s = rng.uniform(0.2, 1.0, n)
    laws = [Coulomb(level, visc), Saturation(level + 0.1, visc + 0.5), DeadZone(level, visc + 0.5),
            Relay(-level, level + 0.3), RegularisedCoulomb(level, visc + 1e-2), ArctanFriction(level),
            Stribeck(mu_s, 0.7 * mu_s, 0.5, 1.0)]     # monotone: (μ_s − μ_k)/v_s <= viscous
    x = rng.standard_normal(n) * rng.choice([0.01, 1.0, 100.0])
    y = rng.standard_normal(n) * rng.choice([0.01, 1.0, 100.0])
    for law in laws:
        assert law.size == n
        jx, jy = law.resolvent_batch(x, lam), law.resolvent_batch(y, lam)
        dj = jx - jy
        assert np.all(dj * (x - y) >= dj * dj - 1e-12 * (1 + np.abs(x) + np.abs(y)) ** 2), law
        ref = np.array([law.entry(i).resolvent(float(x[i]), lam) for i in range(n)])
        tol = 0.0 if law.exact_resolvent else 1e-12
        assert np.allclose(jx, ref, rtol=tol, atol=tol * (1 + np.abs(x).max())), law
        lo, hi = law.bounds(x)
        rlo = np.array([law.entry(i).bounds(float(x[i]))[0] for i in range(n)])
        assert np.allclose(lo, rlo, rtol=1e-14, atol=0), law


def test_batch_laws_merges_a_family_into_one_array_law():
    """A callable ξ ↦ Coulomb(level(ξ)) sampled at the nodes: one group with array parameters, the
    entries' parameters in order; a law object shared by entries stays one group; equal parameters
    stay a number; an array law covers exactly its size."""
    xi = np.linspace(0, 1, 11)
    fam = [Coulomb(0.3 * (1 + 0.5 * math.sin(6 * t)), 0.01) for t in xi]
    z = Zero()
    groups = batch_laws(fam[:5] + [z] + fam[5:] + [z])
    assert len(groups) == 2
    (law, idx), (zl, zidx) = groups
    assert isinstance(law, Coulomb) and law.size == 11 and law.viscous == 0.01
    assert np.array_equal(idx, [0, 1, 2, 3, 4, 6, 7, 8, 9, 10, 11]) and np.array_equal(zidx, [5, 12])
    assert np.array_equal(law.level, [l.level for l in fam])
    arr = Coulomb(np.arange(3.0))
    (g, gi), = batch_laws([arr] * 3)
    assert g is arr and np.array_equal(gi, [0, 1, 2])
    with pytest.raises(ValueError, match="size 3.*covers 2"):
        batch_laws([arr] * 2)
    # a non-monotone family of a class that knows each entry's γ (ScalarLaw.defects) merges whatever
    # the γ: one law, γ its largest entry's, the entries' own γ kept; Coulomb with and without
    # viscous part apart
    (st_law, st_idx), = batch_laws([Stribeck(1.0, 0.5, 0.25), Stribeck(1.0, 0.5, 0.5)])
    assert st_law.size == 2 and st_law.gamma == 2.0 and np.array_equal(st_law.defects(), [2.0, 1.0])
    assert [Stribeck(1.0, 0.5, v).gamma for v in (0.25, 0.5)] == list(st_law.defects())
    assert len(batch_laws([Coulomb(0.2), Coulomb(0.3, 0.1)])) == 2


def test_batch_laws_merges_an_array_law_with_number_parameters_and_other_laws():
    """An array law keeping a parameter as a number (Coulomb(levels, 0.02): what a vectorised
    ξ ↦ Coulomb(level(ξ), 0.02) gives) merged with another object of its class: the entries' parameters in
    order, and the merged law's resolvent is each entry's (a deviated string's build section on the PDE
    plant failed here with a TypeError)."""
    arr = Coulomb(np.array([0.2, 1.5]), 0.02)
    one = Coulomb(0.3, 0.02)
    (law, idx), = batch_laws([arr, one, arr])
    assert np.array_equal(idx, [0, 1, 2]) and law.size == 3 and law.viscous == 0.02
    assert np.array_equal(law.level, [0.2, 0.3, 1.5])
    x = np.array([0.5, -0.1, 2.0])
    want = [Coulomb(lv, 0.02).resolvent(np.array([xx]), 0.7)[0] for lv, xx in zip((0.2, 0.3, 1.5), x)]
    np.testing.assert_array_equal(law.resolvent(x, 0.7), want)


def test_array_parameters_are_validated_per_entry():
    with pytest.raises(ValueError, match=r"Coulomb: level must be finite and >= 0 in every entry, got -1.0 at entry 1"):
        Coulomb(np.array([0.5, -1.0]))
    with pytest.raises(ValueError, match=r"Coulomb: level must be a number or a 1-D numpy array .* got a list"):
        Coulomb([0.5, 1.0])                  # arrays are numpy arrays: a list is no number (strict types)
    with pytest.raises(ValueError, match="one length"):
        Coulomb(np.ones(3), np.ones(2))
    with pytest.raises(ValueError, match="Stribeck: v_s must be finite and > 0"):
        Stribeck(np.ones(2), 0.5, np.array([0.1, 0.0]))
    with pytest.raises(ValueError, match="entry"):
        Coulomb(np.ones(2)).scalar_resolver()
    with pytest.raises(ValueError, match="one value per entry"):
        Nemytskii(Space(3), Coulomb(np.ones(2)))


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 400))
def test_banded_inclusion_array_law_equals_the_per_law_path(seed, n):
    """H y + λ W B(y) ∋ b with B a Coulomb family: the array law (one group, the compiled tabled
    passes with one table per entry) gives the solution of the per-law path (one object and one
    vectorised resolvent per entry) to rounding, and the inclusion holds."""
    rng, level, visc = _arrays(seed, n)
    e = -rng.uniform(0.1, 1.0) * (1.0 + 0.3 * np.sin(np.arange(n - 1) / 40.0))   # smooth coefficients:
    rows = np.zeros(n)                                                           # few metric groups
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    d = rows + rng.uniform(1e-3, 1.0)
    w = np.full(n, rng.uniform(0.5, 2.0))
    lam = float(rng.uniform(0.05, 2.0))
    b = rng.standard_normal(n) * rng.choice([0.1, 1.0, 5.0])
    arr = BandedInclusion([d, e], Coulomb(level, visc), w, lam, window=None, tol=1e-13)
    fam = BandedInclusion([d, e], [Coulomb(a, c) for a, c in zip(level, visc)], w, lam, window=None, tol=1e-13)
    solo = BandedInclusion([d, e], [_Solo(a, c) for a, c in zip(level, visc)], w, lam, window=None, tol=1e-13)
    assert arr._pwl is not None and np.all(arr._pwl[-1] > 0)          # one table per entry, compiled
    assert len({id(g[1]) for g in arr.groups}) <= 2 * len(arr.groups)
    ya, yf, ys = arr.solve(b).value, fam.solve(b).value, solo.solve(b).value
    scale = 1.0 + np.max(np.abs(b) / d)
    assert np.max(np.abs(ya - ys)) <= 1e-10 * scale
    assert np.max(np.abs(yf - ya)) <= 1e-10 * scale
    # the inclusion: f = (b − H y)/(λ w) ∈ F_i(y_i) (to the solver's tolerance)
    Hy = d * ya
    Hy[:-1] += e * ya[1:]
    Hy[1:] += e * ya[:-1]
    f = (b - Hy) / (lam * w)
    lo, hi = Coulomb(level, visc).bounds(ya)
    tol = 1e-8 * scale / lam
    assert np.all(f >= lo - tol) and np.all(f <= hi + tol)


def test_coulomb_tables_are_the_entries_law_tables():
    """Coulomb.tables() (the stacked per-entry tables the banded step reads) equals law_table of
    every entry's own law (its pieces()), level 0 and viscous 0 included."""
    from monotone.solvers.banded.tables import law_table

    law = Coulomb(np.array([0.0, 0.3, 0.5, 0.0]), np.array([0.1, 0.0, 0.2, 0.0]))
    T = law.tables()
    for i in range(law.size):
        t = law_table(law.entry(i))
        assert all(np.array_equal(t[k], T[k][i]) for k in range(4))


class _SoloStribeck(Stribeck):
    """Stribeck without its own ``_params``: the per-law path."""


class _SoloDrop(LinearDrop):
    """LinearDrop without its own ``_params``: the per-law path."""


@settings(deadline=None, max_examples=20)
@given(seed=st.integers(0, 2**31), n=st.integers(2, 300), kind=st.sampled_from(["stribeck", "lineardrop"]))
def test_banded_inclusion_nonmonotone_family_equals_the_per_law_path(seed, n, kind):
    """H y + λ W B(y) ∋ b with B a non-monotone velocity-weakening family whose defect γ_i varies
    along the entries (levels m_i, drop to 0.7 m_i over v_s: γ_i = 0.3 m_i/v_s − viscous): the family
    is ONE group with each entry's own γ (the γ-shifted H̃ is the per-law one, so the step condition
    is not tightened to the largest γ), its solution equals the per-law path's to rounding, and the
    inclusion holds with f ∈ F(y)."""
    rng = np.random.default_rng(seed)
    cls, solo = (Stribeck, _SoloStribeck) if kind == "stribeck" else (LinearDrop, _SoloDrop)
    m = rng.uniform(0.1, 2.0, n)
    vs, visc = float(rng.uniform(0.2, 1.0)), float(rng.uniform(0.0, 0.05))
    laws = [cls(a, 0.7 * a, vs, visc) for a in m]
    gam = np.maximum(0.0, 0.3 * m / vs - visc)
    e = -rng.uniform(0.1, 1.0) * np.ones(n - 1)
    rows = np.zeros(n)
    rows[:-1] += np.abs(e)
    rows[1:] += np.abs(e)
    w = np.full(n, rng.uniform(0.5, 2.0))
    lam = float(rng.uniform(0.05, 2.0))
    d = rows + lam * w * gam + rng.uniform(1e-2, 1.0)           # H − λW diag(γ) diagonally dominant
    b = rng.standard_normal(n) * rng.choice([0.1, 1.0, 5.0])
    fam = BandedInclusion([d, e], laws, w, lam, window=None, tol=1e-13)
    per = BandedInclusion([d, e], [solo(a, 0.7 * a, vs, visc) for a in m], w, lam, window=None, tol=1e-13)
    (law, _), = fam._batches
    assert law.size == n and np.allclose(law.defects(), gam, rtol=1e-14, atol=1e-15)
    assert len(per._batches) == len(set(m.tolist()))               # the reference: one group per law
    assert len(fam.groups) <= 4                                    # (one per power-of-two metric group)
    assert np.array_equal(fam.Ht0, per.Ht0)                        # each entry's own γ-shift
    rf, rp = fam.solve(b), per.solve(b)
    scale = 1.0 + np.max(np.abs(b) / d)
    assert np.max(np.abs(rf.value - rp.value)) <= 1e-10 * scale
    assert rf.tol <= 1e-9 * scale and math.isfinite(rp.tol)
    y = rf.value
    Hy = d * y
    Hy[:-1] += e * y[1:]
    Hy[1:] += e * y[:-1]
    f = (b - Hy) / (lam * w)
    lo, hi = law.bounds(y)
    tol = 1e-8 * scale / lam
    assert np.all(f >= lo - tol) and np.all(f <= hi + tol)


def test_check_step_is_entrywise_for_array_defects():
    """check_step of a law with array parameters compares each entry's λ_i γ_i with 1 (not the
    largest λ with the largest γ), and names the violating entry's γ and λ."""
    law = Stribeck(np.array([1.0, 2.0]), np.array([0.5, 1.0]), 0.5)       # γ = 1, 2
    assert np.array_equal(law.defects(), [1.0, 2.0]) and law.gamma == 2.0
    check_step(law, np.array([0.9, 0.45]))                            # λγ = 0.9, 0.9: admissible
    law.resolvent_batch(np.array([3.0, -3.0]), np.array([0.9, 0.45]))
    with pytest.raises(ValueError, match=r"gamma=2\).*lam=0.5 gives 1 - lam\*gamma = 0"):
        check_step(law, np.array([0.1, 0.5]))
    with pytest.raises(ValueError, match=r"gamma=2\).*lam=0.6"):
        check_step(law, 0.6)
