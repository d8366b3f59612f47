"""Every block documents exactly the ports it declares, and direct feedthrough is as
documented."""

import re

import numpy as np
import pytest

from blocks.actuator_friction import FiveBarActuatorFriction
from blocks.computed_torque_controller import SingularityRobustComputedTorqueController
from blocks.crossing_supervisor import CrossingSupervisor
from blocks.crossing_validator import CrossingValidator
from blocks.five_bar_plant import FiveBarPlant
from blocks.joint_encoder import JointEncoder
from blocks.slot_state_estimator import SlotStateEstimator
from blocks.slotted_computed_torque_controller import SlottedComputedTorqueController
from blocks.slotted_five_bar_plant import SlottedFiveBarPlant
from blocks.slotted_trajectory_source import SlottedFiveBarTrajectorySource
from blocks.state_estimator import FiveBarStateEstimator
from blocks.trajectory_source import FiveBarTrajectorySource
from blocks.tvlqr_controller import TvlqrController
from models.control.computed_torque import ControlLaw
from models.control.lpjts import SlottedControlLaw
from models.control.tvlqr import TvlqrSchedule
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.slotted_five_bar import SlottedFiveBar
from models.planning.lpjts_trajectory import ArchTrajectory
from models.planning.trajectory import paper_trajectory

ROBOT = FiveBar.paper_prototype()
SLOTTED = SlottedFiveBar.issue_prototype()
SCHEDULE = TvlqrSchedule(step=0.001, gain=np.zeros((2, 2, 4)),
                         state=np.array([[0.0, 0.15, 0.0, 0.0]] * 2), torque=np.zeros((2, 2)))


def _ports_in_docstring(system_class):
    doc = system_class.__doc__
    block = doc.split(".. pydrake_system::", 1)[1]
    ports = {"input_ports": [], "output_ports": []}
    current = None
    for line in block.splitlines()[1:]:
        stripped = line.strip()
        if stripped in ("input_ports:", "output_ports:"):
            current = stripped[:-1]
        elif stripped.startswith("- ") and current:
            # "- name (with ...)": a port declared only with that constructor argument.
            ports[current].append(stripped[2:].split(" (", 1)[0])
            if " (" in stripped:
                ports.setdefault("optional", set()).add(ports[current][-1])
        elif stripped.startswith("name:"):
            ports["name"] = stripped.split(":", 1)[1].strip()
        elif stripped and current and not stripped.startswith("-"):
            break
    return ports


def _declared(system):
    return {"input_ports": [system.get_input_port(i).get_name()
                            for i in range(system.num_input_ports())],
            "output_ports": [system.get_output_port(i).get_name()
                             for i in range(system.num_output_ports())]}


BLOCKS = {
    "plant": lambda: FiveBarPlant(robot=ROBOT),
    "source": lambda: FiveBarTrajectorySource(trajectory=paper_trajectory(ROBOT)),
    "source_sampled": lambda: FiveBarTrajectorySource(trajectory=paper_trajectory(ROBOT),
                                                      period=0.001),
    "encoder_ideal": lambda: JointEncoder(period=0.001),
    "encoder_quantized": lambda: JointEncoder(period=0.001, counts_per_revolution=2**17),
    "encoder_delayed": lambda: JointEncoder(period=0.001, delay_samples=2),
    "encoder_one_joint": lambda: JointEncoder(period=0.001, counts_per_revolution=4096,
                                              delay_samples=1, num_joints=1),
    "estimator_sampled": lambda: FiveBarStateEstimator(robot=ROBOT, period=0.001),
    "estimator_continuous": lambda: FiveBarStateEstimator(robot=ROBOT, period=0.0),
    "controller_sampled": lambda: SingularityRobustComputedTorqueController(
        law=ControlLaw(model=ROBOT), period=0.001),
    "controller_continuous": lambda: SingularityRobustComputedTorqueController(
        law=ControlLaw(model=ROBOT), period=0.0),
    "controller_with_retry_law": lambda: SingularityRobustComputedTorqueController(
        law=ControlLaw(model=ROBOT, epsilon=0.02, epsilon_s=0.02), period=0.001,
        retry_law=ControlLaw(model=ROBOT)),
    "tvlqr_sampled": lambda: TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.001),
    "tvlqr_continuous": lambda: TvlqrController(schedule=SCHEDULE, model=ROBOT, period=0.0),
    "slotted_plant": lambda: SlottedFiveBarPlant(robot=SLOTTED),
    "slotted_source": lambda: SlottedFiveBarTrajectorySource(trajectory=ArchTrajectory(SLOTTED)),
    "slot_estimator_encoder": lambda: SlotStateEstimator(robot=SLOTTED),
    "slot_estimator_reference": lambda: SlotStateEstimator(robot=SLOTTED,
                                                           theta_source="reference"),
    "slotted_controller_sampled": lambda: SlottedComputedTorqueController(
        law=SlottedControlLaw(model=SLOTTED), period=0.001),
    "slotted_controller_continuous": lambda: SlottedComputedTorqueController(
        law=SlottedControlLaw(model=SLOTTED, kind="classical"), period=0.0),
}

# Float-only helper blocks of the MultibodyPlant adapter: documented ports only.
def _multibody_outputs():
    from diagrams.multibody_five_bar import build_multibody_five_bar

    adapter = build_multibody_five_bar(robot=ROBOT)
    return adapter.GetSubsystemByName("multibody_outputs")


def _visual_positions():
    from pydrake.geometry import SceneGraph

    from blocks.visual_positions import FiveBarVisualPositions
    from diagrams.visualization import add_visual_five_bar_plant
    from models.mechanisms.five_bar_sdf import ACTUATED_JOINTS, PASSIVE_JOINTS

    plant = add_visual_five_bar_plant(SceneGraph(), ROBOT)
    return FiveBarVisualPositions(
        robot=ROBOT, num_positions=plant.num_positions(),
        position_indices={name: plant.GetJointByName(name).position_start()
                          for name in (*ACTUATED_JOINTS, *PASSIVE_JOINTS)})


FLOAT_ONLY_BLOCKS = {
    "crossing_validator": lambda: CrossingValidator(model=ROBOT, windows=[(0.25, 0.45)],
                                                    planned_modes=[-1], delay_samples=1),
    "crossing_supervisor": lambda: CrossingSupervisor(robot=ROBOT, reaction="hold"),
    "actuator_friction": lambda: FiveBarActuatorFriction(robot=ROBOT),
    "multibody_outputs": _multibody_outputs,
    "visual_positions": _visual_positions,
}

# (block, input, output, direct feedthrough?) as the docstrings state.
FEEDTHROUGH = [
    ("plant", "actuation", "joint_state", False),
    ("plant", "actuation", "end_effector_state", False),
    ("encoder_ideal", "joint_state", "measured_joint_state", True),
    ("encoder_quantized", "joint_state", "measured_joint_state", True),
    ("encoder_delayed", "joint_state", "measured_joint_state", False),
    ("encoder_one_joint", "joint_state", "measured_joint_state", False),
    ("estimator_sampled", "measured_joint_state", "estimated_end_effector_state", True),
    ("estimator_continuous", "measured_joint_state", "assembly_mode", True),
    ("controller_sampled", "estimated_state", "actuation", False),
    ("controller_continuous", "estimated_state", "actuation", True),
    ("controller_continuous", "desired_acceleration", "sigma", True),
    ("controller_with_retry_law", "law_selection", "actuation", False),
    ("tvlqr_sampled", "estimated_end_effector_state", "actuation", False),
    ("tvlqr_continuous", "estimated_end_effector_state", "actuation", True),
    ("tvlqr_continuous", "estimated_state", "inverse_condition", True),
    ("slotted_plant", "actuation", "joint_state", False),
    ("slotted_plant", "actuation", "passive_joint_state", False),
    ("slot_estimator_encoder", "measured_slot_state", "estimated_passive_joint_state", True),
    ("slot_estimator_reference", "estimated_end_effector_state",
     "estimated_passive_joint_state", True),
    ("slotted_controller_sampled", "estimated_passive_joint_state", "actuation", False),
    ("slotted_controller_sampled", "estimated_state", "sigma_p", False),
    ("slotted_controller_continuous", "estimated_passive_joint_state", "actuation", True),
    ("slotted_controller_continuous", "desired_acceleration", "inverse_condition", True),
]


@pytest.mark.parametrize("name", sorted(BLOCKS) + sorted(FLOAT_ONLY_BLOCKS))
def test_docstring_ports_equal_declared_ports(name):
    system = {**BLOCKS, **FLOAT_ONLY_BLOCKS}[name]()
    documented = _ports_in_docstring(type(system))
    declared = _declared(system)
    present = {*declared["input_ports"], *declared["output_ports"]}
    optional = documented.get("optional", set())
    for kind in ("input_ports", "output_ports"):
        assert [port for port in documented[kind]
                if port not in optional or port in present] == declared[kind]
    assert re.match(r"^\w+$", documented["name"])


@pytest.mark.parametrize("name, input_name, output_name, expected", FEEDTHROUGH)
def test_direct_feedthrough_as_documented(name, input_name, output_name, expected):
    system = BLOCKS[name]()
    assert system.HasDirectFeedthrough(system.GetInputPort(input_name).get_index(),
                                       system.GetOutputPort(output_name).get_index()) is expected


@pytest.mark.parametrize("name, input_name, output_name, expected", [
    ("crossing_validator", "measured_joint_state", "validated_assembly_mode", False),
    ("crossing_validator", "actuation", "crossing_validated", False),
    ("crossing_validator", "actuation", "log_likelihood_ratio", False),
    ("crossing_supervisor", "desired_state", "desired_state", True),
    ("crossing_supervisor", "crossing_validated", "supervisor_state", False),
])
def test_float_only_feedthrough_as_documented(name, input_name, output_name, expected):
    system = FLOAT_ONLY_BLOCKS[name]()
    assert system.HasDirectFeedthrough(system.GetInputPort(input_name).get_index(),
                                       system.GetOutputPort(output_name).get_index()) is expected


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_scalar_conversion_to_autodiff(name):
    system = BLOCKS[name]()
    converted = system.ToAutoDiffXd()
    assert _declared(converted) == _declared(system)


@pytest.mark.parametrize("name", sorted(BLOCKS))
def test_symbolic_conversion_is_refused_by_drake(name):
    """float and AutoDiffXd only (blocks/scalar_types.py): Drake's own message, at
    conversion time, rather than a failure inside the first evaluation."""
    system = BLOCKS[name]()
    with pytest.raises(RuntimeError, match=r"does not support scalar conversion to type "
                                           r".*symbolic\.Expression"):
        system.ToSymbolic()
    converted = system.ToAutoDiffXd()
    with pytest.raises(RuntimeError, match="does not support scalar conversion"):
        converted.ToSymbolic()


@pytest.mark.parametrize("name", sorted(FLOAT_ONLY_BLOCKS))
@pytest.mark.parametrize("conversion, scalar", [("ToAutoDiffXd", "AutoDiffXd"),
                                                ("ToSymbolic", "Expression")])
def test_float_only_blocks_refuse_conversion_with_a_clear_message(name, conversion, scalar):
    system = FLOAT_ONLY_BLOCKS[name]()
    with pytest.raises(RuntimeError, match=f"does not support scalar conversion to type "
                                           f".*{scalar}"):
        getattr(system, conversion)()
    assert "Float only" in type(system).__doc__


def test_the_multibody_plant_adapter_refuses_autodiff_conversion():
    """The limitation documented in README and in the adapter's blocks: the multibody loop
    cannot be linearized."""
    from diagrams.multibody_five_bar import build_multibody_five_bar

    with pytest.raises(RuntimeError, match="does not support scalar conversion"):
        build_multibody_five_bar(robot=ROBOT).ToAutoDiffXd()
