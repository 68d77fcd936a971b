"""Shared toy-plant tables for the controller tests (built once per session, seconds)."""
import numpy as np
import pytest

from motorlab.plants.toy import ToyPlant
from motorlab.stages.identify import avm_table, gains_table

DT = 0.003


@pytest.fixture(scope="session")
def toy_tables():
    plant = ToyPlant()
    rng = np.random.default_rng(1234)
    avm = avm_table(plant=plant, n_locations=30, dt=DT, rng=rng)
    gains = gains_table(plant=plant, avm=avm, n_lhs=40, n_extra=0, dt=DT, rng=rng)
    U = rng.uniform(0.0, 1.0, size=(2000, plant.n_muscles))
    eq = {"u": U, "q": plant.equilibrium(U), "converged": np.ones(len(U), bool)}
    return {"avm": avm, "gains": gains, "equilibria": eq}


@pytest.fixture
def toy():
    return ToyPlant()
