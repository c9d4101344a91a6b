"""Shared fixtures: the default world and renderers of it (one per seed), small simulated
texture data sets, each made once per test session; and the hypothesis profile: examples
derived from each test, the same on every run and machine (a failure in CI is then a failure
here too); ``HYPOTHESIS_PROFILE=explore`` draws new ones."""

import os
from pathlib import Path

import cv2
import pytest
from hypothesis import settings
from threadpoolctl import threadpool_limits

from navigation.sim.datasets.texture import write_texture_dataset
from navigation.sim.render import Renderer
from navigation.world import World, default_world

settings.register_profile("repeatable", derandomize=True, print_blob=True)
settings.register_profile("explore", print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))
# numpy's BLAS on one thread, as ``mailbot`` runs it (navigation/cli/entry.py): its idle
# threads spin on a core after each call, beside the daemons the tests start
threadpool_limits(1, user_api="blas")
cv2.setNumThreads(1)  # and OpenCV on one thread, as mailbot runs it


@pytest.fixture(scope="session")
def texture_train(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two simulated photographs (640 x 480) of floor and of ceiling, seed 11."""
    out = tmp_path_factory.mktemp("texture_train")
    write_texture_dataset(out, frames=2, seed=11)
    return out


@pytest.fixture(scope="session")
def texture_test(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One further photograph of each class, seed 12 (independent of the training set)."""
    out = tmp_path_factory.mktemp("texture_test")
    write_texture_dataset(out, frames=1, seed=12)
    return out


@pytest.fixture(scope="session")
def world() -> World:
    """The thesis corridor, the map that ships with the project."""
    return default_world()


@pytest.fixture(scope="session")
def renderer_for(world: World):
    """``renderer_for(seed)``: a renderer of the default world whose textures come from
    ``seed``, made once per seed and session (building one draws its textures)."""
    made: dict[int, Renderer] = {}

    def get(seed: int = 0) -> Renderer:
        if seed not in made:
            made[seed] = Renderer(world, seed=seed)
        return made[seed]

    return get


@pytest.fixture(scope="session")
def renderer(renderer_for) -> Renderer:
    """The default world's renderer, seed 0."""
    return renderer_for(0)
