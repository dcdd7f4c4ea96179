"""Shared fixtures for the belief tests."""

from __future__ import annotations

import pytest

from ozmimic.belief import BeliefTracker, DialogModel
from ozmimic.domain import Domain, load_domain


@pytest.fixture(scope="session")
def museum() -> Domain:
    return load_domain("museum")


@pytest.fixture(scope="session")
def model(museum: Domain) -> DialogModel:
    return DialogModel.from_domain(museum)


@pytest.fixture(scope="session")
def tracker(model: DialogModel) -> BeliefTracker:
    return BeliefTracker(model)
