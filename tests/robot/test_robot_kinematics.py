"""Eq. (1): the Jacobian of the one FK definition equals finite differences."""

import numpy as np
import pytest

from cobra_cli.robot.description import load_description
from cobra_cli.robot.kinematics import Kinematics


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_jacobian_matches_finite_differences(seed):
    desc = load_description()
    kin = Kinematics(desc)
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, kin.nx)
    J = kin.jacobian(X)
    h = 1e-6
    Jfd = np.empty_like(J)
    for k in range(kin.nx):
        e = np.zeros(kin.nx)
        e[k] = h
        Jfd[:, k] = (kin.fk(X + e) - kin.fk(X - e)).T.ravel() / (2 * h)  # link by link, x y z
    assert np.max(np.abs(J - Jfd)) < 1e-6
    # the velocity function is J Xdot
    Xd = rng.normal(size=kin.nx)
    _, Pd = kin.velocities(X, Xd)
    assert np.allclose(Pd.T.ravel(), J @ Xd, atol=1e-12)


def test_fk_batch_matches_single():
    desc = load_description()
    kin = Kinematics(desc)
    rng = np.random.default_rng(3)
    for T in (1, 5, 70, 600):
        X = rng.uniform(-1, 1, (T, kin.nx))
        P = kin.fk_batch(X)
        assert P.shape == (T, 3, desc.n_links)
        for k in (0, T // 2, T - 1):
            assert np.allclose(P[k], kin.fk(X[k]))
