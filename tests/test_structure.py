"""The shear building against closed-form results for a uniform chain."""

import numpy as np
import pytest

from sstt_mj.structure.building import ShearBuilding


def closed_form_frequencies(n, k, m):
    """Uniform shear building, fixed base, free top: w_r = 2 sqrt(k/m) sin((2r-1)pi/(2(2n+1)))."""
    r = np.arange(1, n + 1)
    return 2 * np.sqrt(k / m) * np.sin((2 * r - 1) * np.pi / (2 * (2 * n + 1))) / (2 * np.pi)


@pytest.mark.parametrize("n", [2, 3, 6, 10])
def test_frequencies_match_closed_form(n):
    b = ShearBuilding(floors=n, floor_mass=35.0, first_frequency_hz=2.5)
    f = b.natural_frequencies_hz
    # the chain eigenproblem and the closed form differ only by round-off
    np.testing.assert_allclose(f, closed_form_frequencies(n, b.story_stiffness, 35.0), rtol=1e-10)
    np.testing.assert_allclose(b.modes()[0], f, rtol=1e-10)
    assert f[0] == pytest.approx(2.5, rel=1e-12)


def test_paper_building():
    b = ShearBuilding()
    assert (b.floors, b.floor_mass, b.first_frequency_hz, b.damping_ratio) == (6, 35.0, 2.5, 0.05)
    # closed form inverted for k: k = m (2 pi f1 / (2 sin(pi/26)))^2
    k = 35.0 * (2 * np.pi * 2.5 / (2 * np.sin(np.pi / 26))) ** 2
    assert b.story_stiffness == pytest.approx(k, rel=1e-10)


def test_story_damping_is_stiffness_proportional():
    b = ShearBuilding()
    freqs, zetas, phi = b.modes()
    # 5 % in mode 1, rising linearly with frequency (c = a1 k)
    np.testing.assert_allclose(zetas, 0.05 * freqs / freqs[0], rtol=1e-12)
    M, C, K = b.matrices()
    # modal damping matrix is diagonal: classical damping
    Cm = phi.T @ C @ phi
    assert np.max(np.abs(Cm - np.diag(np.diag(Cm)))) < 1e-9 * np.max(np.abs(Cm))
    np.testing.assert_allclose(np.diag(Cm), 2 * zetas * 2 * np.pi * freqs, rtol=1e-9)


def test_rayleigh_hits_modes_one_and_two():
    b = ShearBuilding(damping_model="rayleigh")
    _, zetas, _ = b.modes()
    np.testing.assert_allclose(zetas[:2], 0.05, rtol=1e-12)
    assert b.mass_proportional_coefficient > 0


def test_split_reassembles_the_entire_structure():
    """Stiffness of the parts plus the interface spring equals the entire stiffness."""
    b = ShearBuilding()
    exp, comp = b.split(2)
    assert exp.floors == (1, 2) and comp.floors == (3, 4, 5, 6)
    _, C, K = b.matrices()
    k, c = b.story_stiffness, b.story_damping
    # In u-coordinates the entire K is block-diag(K_e, K_c) plus the coupling of story 3
    # acting between floor 2 and floor 3; K_c already holds story 3 at its base.
    Kasm = np.zeros((6, 6))
    Kasm[:2, :2] = exp.K
    Kasm[2:, 2:] = comp.K
    Kasm[1, 1] += k
    Kasm[1, 2] = Kasm[2, 1] = -k
    np.testing.assert_allclose(Kasm, K, rtol=1e-14)
    assert comp.base_story_stiffness == k and comp.base_story_damping == c


@pytest.mark.parametrize("kwargs", [dict(floors=1), dict(floor_mass=0), dict(first_frequency_hz=-1),
                                    dict(damping_ratio=1.5), dict(damping_model="modal")])
def test_bad_building_is_refused(kwargs):
    with pytest.raises(ValueError):
        ShearBuilding(**kwargs)


@pytest.mark.parametrize("i", [0, 6, 2.5])
def test_bad_split_is_refused(i):
    with pytest.raises(ValueError, match="split floor"):
        ShearBuilding().split(i)
