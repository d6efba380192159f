"""model.py split into the argument checks, the evaluation and the model (issue 13).

The constants of ``mesa_rtd_models.mjr.model`` keep their values, the arguments become the
model's attributes, and the parts of the arm never import the model. Where each name lives and
how the parts are combined is free to change.
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

import mesa_rtd_models.mjr.model as model_module
from mesa_rtd_models.mjr import MultiJointRobot

MJR = Path(model_module.__file__).parent

#: The constants of model.py before the split, with their values.
CONSTANTS = {
    "MAX_JOINT_SEGMENTS": 40,
    "MAX_SEGMENTS": 1000,
    "MAX_GRID_SIZE": 1_000_000,
    "DEFAULT_GRID_SIZE": 20,
    "MAX_TABLE_VALUES": 2**27,
    "INITIAL_POSES": ("straight", "random"),
    "MAX_DEADLOCK_WINDOW": 1_000_000,
    "MAX_INT64": 2**63 - 1,
    "EVALUATION_SEED": 14,
}


@pytest.mark.parametrize(("name", "value"), CONSTANTS.items())
def test_the_moved_constants_stay_importable_from_the_model(name, value):
    assert getattr(model_module, name) == value


def test_the_arguments_become_the_models_attributes():
    arm = MultiJointRobot(rng=0, state_encoder="pose", reward="sparse", cell_size=0.5)
    assert (arm.state_encoder_name, arm.reward_name) == ("pose", "sparse")
    assert arm.state_encoder.grid_size == arm.grid_size == 18  # ceil(9 / 0.5)
    assert (arm.cell_size, arm.learns, arm.random_pose) == (0.5, True, False)


#: The model's users: the engine (and its set-up, which reads a built model), the PettingZoo
#: environments and the page (with its policy folder and training thread). Every other module is
#: a part the model builds on.
USERS = {"__init__", "model", "engine", "engine_setup", "app", "env", "policy_folder", "training"}
#: The modules the model builds on; none may import it (the model's users may).
PARTS = [path.stem for path in sorted(MJR.glob("*.py")) if path.stem not in USERS]


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


@pytest.mark.parametrize("part", PARTS)
def test_no_part_of_the_arm_imports_the_model(part):
    assert "mesa_rtd_models.mjr.model" not in _imports(MJR / f"{part}.py")


def test_importing_the_parts_does_not_import_the_model():
    # The package's __init__ imports the model for
    # `from mesa_rtd_models.mjr import MultiJointRobot`, so it is bypassed: a bare package object
    # stands in for it.
    code = f"""
import sys, types, importlib
package = types.ModuleType("mesa_rtd_models.mjr")
package.__path__ = [{str(MJR)!r}]
sys.modules["mesa_rtd_models.mjr"] = package
for part in {PARTS!r}:
    importlib.import_module("mesa_rtd_models.mjr." + part)
print("mesa_rtd_models.mjr.model" in sys.modules)
"""
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=MJR.parents[1]
    )
    assert result.stdout.strip() == "False"
