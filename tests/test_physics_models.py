"""Every model compiles, is fully named, and steps 1 s under feedback control with no warning."""
import re

import mujoco
import numpy as np
import pytest

from manip.physics.feedback import GAINS, pd_command
from manip.physics.payloads import object_set
from manip.physics.plant import MODELS, Plant, models_dir

MODEL_FILES = sorted(models_dir().glob("*.xml"))
NAMED = ("body", "joint", "geom", "site", "actuator", "camera", "light")


def test_every_model_file_is_listed():
    assert {p.name for p in MODEL_FILES} == {m.file for m in MODELS.values()}


@pytest.mark.parametrize("path", MODEL_FILES, ids=lambda p: p.name)
def test_model_compiles_and_names_every_element(path):
    m = mujoco.MjModel.from_xml_path(str(path))
    for kind in NAMED:
        count = getattr(m, "n" + ("cam" if kind == "camera" else "jnt" if kind == "joint" else
                                  "u" if kind == "actuator" else kind))
        first = 1 if kind == "body" else 0  # body 0 is the world
        for i in range(first, count):
            assert getattr(m, kind)(i).name, f"{path.name}: unnamed {kind} {i}"
    assert m.ncam >= 1
    assert "Units: SI" in path.read_text()


@pytest.mark.parametrize("model", sorted(MODELS))
def test_model_steps_one_second_without_warning(model):
    plant = Plant(model, 3)
    plant.set_payloads(object_set("fig6"))
    kp, kd = GAINS[model]
    target = np.full((3, plant.ndof), 0.5)
    for _ in range(int(1.0 / plant.dt)):
        plant.step(pd_command(kp, kd, target, 0.0, plant.qpos, plant.qvel))
    assert plant.warnings() == {}
    assert np.isfinite(plant.qpos).all()
    assert np.abs(plant.qpos - 0.5).max() < 0.5  # feedback pulled every member towards the target


def test_mjcf_header_documents_payload_and_sources():
    arm = (models_dir() / "two_link_arm.xml").read_text()
    assert re.search(r"Winter", arm) and "l1 = 0.30 m" in arm and "l2 = 0.35 m" in arm
