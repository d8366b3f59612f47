"""The MultibodyPlant five-bar (SDF + ball constraint + friction) against the model library.

Oracles: the committed SDF is the generator's output; Drake's parser sees 4 revolute
joints and actuators on the base joints only; the plant's kinetic energy equals the
analytic ``½ ẋᵀ M_x ẋ`` (so the SDF inertias are the base parameters); gravity along the
joint axes produces no generalized force; and the same torque history, open loop, moves
both plants alike, the difference shrinking linearly with the time step (it is the
discrete plant's first-order step, not a modelling difference).
"""

import math

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, EventStatus
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial
from scipy.integrate import solve_ivp

from blocks.actuator_friction import FiveBarActuatorFriction
from blocks.five_bar_plant import FiveBarPlant
from diagrams.multibody_five_bar import (
    build_multibody_five_bar,
    distal_tip_positions,
    loop_closure_error,
    multibody_joint_configuration,
    multibody_plant_of,
    set_multibody_five_bar_state,
)
from models.mechanisms.five_bar import FiveBar
from models.mechanisms.five_bar_sdf import (
    ACTUATED_JOINTS,
    END_EFFECTOR_LINK,
    END_EFFECTOR_SOCKET_LINK,
    NEGLIGIBLE_MASS,
    PACKAGE_XML_PATH,
    PAPER_SDF_PATH,
    PAPER_SDF_URL,
    PASSIVE_JOINTS,
    PROXIMAL_LINKS,
    VERTICAL_LOAD_RADIUS,
    VERTICAL_SDF_PATH,
    five_bar_sdf,
)
from models.planning.trajectory import CrossingTrajectory, Leg

PAPER = FiveBar.paper_prototype()
ASYMMETRIC = FiveBar(base_joints=((-0.06, 0.0), (0.055, 0.005)),
                     proximal_lengths=(0.09, 0.095), distal_lengths=(0.1, 0.085),
                     proximal_inertias=(0.012, 0.015), end_effector_mass=0.45,
                     coulomb_friction=(0.3, 0.4), friction_offsets=(0.05, -0.02))
FRICTIONLESS = FiveBar(coulomb_friction=(0.0, 0.0), friction_offsets=(0.0, 0.0))
VERTICAL = FiveBar.vertical_prototype()
ROBOTS = {"paper": PAPER, "asymmetric": ASYMMETRIC}
ANALYTIC_PLANT_PORTS = {"inputs": {"actuation": 2},
                        "outputs": {"joint_state": 4, "end_effector_state": 4,
                                    "assembly_mode": 1}}


# ----------------------------------------------------------------- the SDF model
def test_committed_sdf_is_the_generator_output_for_the_paper_prototype():
    assert PAPER_SDF_PATH.read_text(encoding="utf-8") == five_bar_sdf(PAPER), (
        "models/mechanisms/five_bar.sdf is stale: run `python -m models.mechanisms.five_bar_sdf`")


def test_committed_vertical_sdf_is_the_generator_output():
    assert VERTICAL_SDF_PATH.read_text(encoding="utf-8") == five_bar_sdf(
        VERTICAL, load_radius=VERTICAL_LOAD_RADIUS), (
        "models/mechanisms/five_bar_vertical.sdf is stale: run "
        "`python -m models.mechanisms.five_bar_sdf`")


def test_vertical_sdf_carries_the_link_inertias_and_a_sphere_load():
    plant, _ = _parsed_plant(VERTICAL_SDF_PATH.read_text(encoding="utf-8"))
    context = plant.CreateDefaultContext()
    for arm in (0, 1):
        proximal = plant.GetBodyByName(PROXIMAL_LINKS[arm])
        about_joint = proximal.CalcSpatialInertiaInBodyFrame(context)
        assert about_joint.get_mass() == pytest.approx(VERTICAL.proximal_masses[arm])
        assert about_joint.CalcRotationalInertia().get_moments()[2] == pytest.approx(
            VERTICAL.proximal_inertias[arm], rel=1e-12)
        np.testing.assert_allclose(about_joint.get_com(),
                                   [VERTICAL.proximal_com_distances[arm], 0, 0])
        distal = plant.GetBodyByName(f"distal_{arm + 1}").CalcSpatialInertiaInBodyFrame(context)
        assert distal.get_mass() == pytest.approx(VERTICAL.distal_masses[arm])
        np.testing.assert_allclose(distal.get_com(), [VERTICAL.distal_com_distances[arm], 0, 0])
        about_com = distal.Shift(distal.get_com()).CalcRotationalInertia().get_moments()[2]
        assert about_com == pytest.approx(VERTICAL.distal_inertias[arm], rel=1e-12)
    load = plant.GetBodyByName(END_EFFECTOR_LINK)
    socket = plant.GetBodyByName(END_EFFECTOR_SOCKET_LINK)
    assert load.default_mass() + socket.default_mass() == pytest.approx(0.5)
    moment = load.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia().get_moments()
    assert moment[2] == pytest.approx(0.4 * load.default_mass() * VERTICAL_LOAD_RADIUS ** 2)
    assert plant.GetJointByName("end_effector_bearing").type_name() == "revolute"


@pytest.mark.parametrize("load_radius", [None, VERTICAL_LOAD_RADIUS])
@pytest.mark.parametrize("position, velocity", [((0.06, 0.25), (0.1, -0.2)),
                                                ((0.02, 0.2), (-0.3, 0.1))])
def test_vertical_plant_energies_and_gravity_equal_the_analytic_model(load_radius, position,
                                                                      velocity):
    """Kinetic energy ½ vᵀM v and potential energy of the multibody tree (gravity in the
    plane) against the analytic model's; Drake's potential is zero at its own origin, so
    it is compared by differences between two configurations."""
    diagram = build_multibody_five_bar(robot=VERTICAL, load_radius=load_radius)
    plant = multibody_plant_of(diagram)
    np.testing.assert_allclose(plant.gravity_field().gravity_vector(), [0.0, -9.81, 0.0])
    energies = []
    for x, x_dot in ((position, velocity), ((0.06, 0.22), (0.0, 0.0))):
        context = diagram.CreateDefaultContext()
        set_multibody_five_bar_state(multibody_five_bar=diagram, root_context=context,
                                     robot=VERTICAL, end_effector_position=x,
                                     end_effector_velocity=x_dot)
        plant_context = plant.GetMyContextFromRoot(context)
        energies.append((plant.CalcKineticEnergy(plant_context),
                         plant.CalcPotentialEnergy(plant_context),
                         VERTICAL.kinetic_energy(np.array(x), np.array(x_dot)),
                         VERTICAL.potential_energy(np.array(x))))
    (kinetic, potential, kinetic_model, potential_model), (_, potential_0, _, model_0) = energies
    assert kinetic == pytest.approx(kinetic_model, rel=1e-6)
    assert potential - potential_0 == pytest.approx(potential_model - model_0, rel=1e-6,
                                                     abs=1e-9)


def _parsed_plant(sdf_text=None, url=None):
    plant = MultibodyPlant(1e-3)
    parser = Parser(plant)
    if url is None:
        (model,) = parser.AddModelsFromString(sdf_text, "sdf")
    else:
        parser.package_map().AddPackageXml(str(PACKAGE_XML_PATH))
        (model,) = parser.AddModels(url=url)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", model))
    plant.Finalize()
    return plant, model


@pytest.mark.parametrize("source", ["generated_paper", "generated_asymmetric", "package_url"])
def test_sdf_parses_with_four_revolute_joints_and_actuators_on_the_base_joints(source):
    if source == "package_url":
        robot, (plant, model) = PAPER, _parsed_plant(url=PAPER_SDF_URL)
    else:
        robot = ROBOTS[source.removeprefix("generated_")]
        plant, model = _parsed_plant(five_bar_sdf(robot))
    joints = [plant.get_joint(index) for index in plant.GetJointIndices(model)]
    revolute = sorted(j.name() for j in joints if j.type_name() == "revolute")
    assert revolute == sorted(ACTUATED_JOINTS + PASSIVE_JOINTS)
    assert all(j.type_name() in ("revolute", "weld") for j in joints)
    for name in revolute:
        np.testing.assert_array_equal(plant.GetJointByName(name).revolute_axis(), [0, 0, 1])
    actuated = sorted(plant.get_joint_actuator(index).joint().name()
                      for index in plant.GetJointActuatorIndices())
    assert actuated == sorted(ACTUATED_JOINTS)
    assert plant.num_positions() == 4 and plant.num_actuators() == 2


@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_sdf_inertias_are_the_base_parameters(robot_name):
    robot = ROBOTS[robot_name]
    plant, _ = _parsed_plant(five_bar_sdf(robot))
    context = plant.CreateDefaultContext()
    for arm in (0, 1):
        body = plant.GetBodyByName(PROXIMAL_LINKS[arm])
        inertia_about_joint = body.CalcSpatialInertiaInBodyFrame(context).CalcRotationalInertia()
        assert inertia_about_joint.get_moments()[2] == pytest.approx(
            robot.proximal_inertias[arm], rel=1e-12)
    tip_mass = sum(plant.GetBodyByName(name).default_mass()
                   for name in (END_EFFECTOR_LINK, END_EFFECTOR_SOCKET_LINK))
    assert tip_mass == pytest.approx(robot.end_effector_mass, rel=1e-12)
    for name in ("distal_1", "distal_2"):
        assert plant.GetBodyByName(name).default_mass() == NEGLIGIBLE_MASS


# ----------------------------------------------------------------- the adapter's interface
def test_ports_are_exactly_those_of_the_analytic_plant():
    diagram = build_multibody_five_bar(robot=PAPER)
    inputs = {diagram.get_input_port(i).get_name(): diagram.get_input_port(i).size()
              for i in range(diagram.num_input_ports())}
    outputs = {diagram.get_output_port(i).get_name(): diagram.get_output_port(i).size()
               for i in range(diagram.num_output_ports())}
    assert {"inputs": inputs, "outputs": outputs} == ANALYTIC_PLANT_PORTS
    assert diagram.get_name() == "multibody_five_bar"
    names = sorted(system.get_name() for system in diagram.GetSystems())
    assert names == ["actuator_friction", "multibody_outputs", "plant"]


@pytest.mark.parametrize("keyword, value, message", [
    ("time_step", 0.0, "time_step must be positive"),
    ("contact_approximation", "tamsi", "contact_approximation must be one of"),
    ("initial_end_effector_position", (0.0, 0.4), "out of reach"),
])
def test_bad_construction_arguments_are_refused_with_a_clear_message(keyword, value, message):
    with pytest.raises(ValueError, match=message):
        build_multibody_five_bar(robot=PAPER, **{keyword: value})


def _outputs(diagram, context):
    return {name: diagram.GetOutputPort(name).Eval(context)
            for name in ANALYTIC_PLANT_PORTS["outputs"]}


STATES = [
    ("paper", (0.0, 0.15), (0.0, 0.0)),
    ("paper", (0.03, 0.11), (0.2, -0.1)),
    ("paper", (0.0, 0.02), (-0.05, 0.3)),
    ("paper", (-0.048, 0.067), (0.0, -0.374)),  # next to S, the paper's crossing point
    ("asymmetric", (-0.02, 0.13), (0.1, 0.15)),
]


@pytest.mark.parametrize("robot_name, position, velocity", STATES)
def test_initial_state_helper_reproduces_the_end_effector_state(robot_name, position,
                                                                velocity):
    robot = ROBOTS[robot_name]
    diagram = build_multibody_five_bar(robot=robot)
    context = diagram.CreateDefaultContext()
    set_multibody_five_bar_state(multibody_five_bar=diagram, root_context=context,
                                 robot=robot, end_effector_position=position,
                                 end_effector_velocity=velocity)
    outputs = _outputs(diagram, context)
    q = robot.inverse_geometry(position)
    np.testing.assert_allclose(outputs["joint_state"][:2], q, atol=1e-12)
    np.testing.assert_allclose(outputs["joint_state"][2:],
                               robot.joint_velocity(position, q, velocity), atol=1e-12)
    np.testing.assert_allclose(outputs["end_effector_state"], [*position, *velocity],
                               atol=1e-12)
    assert outputs["assembly_mode"][0] == robot.assembly_mode(position)
    assert loop_closure_error(multibody_five_bar=diagram, root_context=context,
                              robot=robot) < 1e-12
    tips = distal_tip_positions(multibody_five_bar=diagram, root_context=context, robot=robot)
    plant = multibody_plant_of(diagram)
    tip_velocities = [
        plant.GetBodyByName(name).EvalSpatialVelocityInWorld(
            plant.GetMyContextFromRoot(context)).translational()
        for name in (END_EFFECTOR_LINK, END_EFFECTOR_SOCKET_LINK)]
    np.testing.assert_allclose(tips[1, :2], position, atol=1e-12)
    np.testing.assert_allclose(tip_velocities[1][:2], velocity, atol=1e-12)


def test_initial_state_helper_refuses_the_wrong_assembly_mode():
    diagram = build_multibody_five_bar(robot=PAPER)
    context = diagram.CreateDefaultContext()
    upper, lower = (0.0, 0.15), (0.0, 0.02)  # A and B of Table 2, either side of S
    assert PAPER.assembly_mode(upper) == -PAPER.assembly_mode(lower)
    set_multibody_five_bar_state(multibody_five_bar=diagram, root_context=context,
                                 robot=PAPER, end_effector_position=upper,
                                 assembly_mode=PAPER.assembly_mode(upper))
    with pytest.raises(ValueError, match="assembly mode"):
        set_multibody_five_bar_state(multibody_five_bar=diagram, root_context=context,
                                     robot=PAPER, end_effector_position=lower,
                                     assembly_mode=PAPER.assembly_mode(upper))


@pytest.mark.parametrize("position", [(0.0, 0.15), (0.02, 0.05)])
def test_default_context_starts_at_rest_at_the_initial_position(position):
    diagram = build_multibody_five_bar(robot=PAPER, initial_end_effector_position=position)
    outputs = _outputs(diagram, diagram.CreateDefaultContext())
    np.testing.assert_allclose(outputs["end_effector_state"], [*position, 0, 0], atol=1e-12)


@pytest.mark.parametrize("robot_name, position, velocity", STATES)
def test_kinetic_energy_equals_the_analytic_model(robot_name, position, velocity):
    """½ vᵀ M(q) v of the multibody tree = ½ ẋᵀ (m I + Jᵀ Z J) ẋ: the SDF carries the
    base parameters (up to the distal links' negligible masses)."""
    robot = ROBOTS[robot_name]
    diagram = build_multibody_five_bar(robot=robot)
    context = diagram.CreateDefaultContext()
    set_multibody_five_bar_state(multibody_five_bar=diagram, root_context=context,
                                 robot=robot, end_effector_position=position,
                                 end_effector_velocity=velocity)
    plant = multibody_plant_of(diagram)
    energy = plant.CalcKineticEnergy(plant.GetMyContextFromRoot(context))
    expected = robot.kinetic_energy(np.array(position), np.array(velocity))
    assert energy == pytest.approx(expected, rel=1e-5, abs=1e-15)


@pytest.mark.parametrize("position", [(0.0, 0.15), (0.03, 0.11), (0.0, 0.02)])
def test_gravity_along_the_joint_axes_produces_no_generalized_force(position):
    diagram = build_multibody_five_bar(robot=PAPER, initial_end_effector_position=position)
    plant = multibody_plant_of(diagram)
    assert np.linalg.norm(plant.gravity_field().gravity_vector()) > 9.0
    plant_context = plant.GetMyContextFromRoot(diagram.CreateDefaultContext())
    np.testing.assert_allclose(plant.CalcGravityGeneralizedForces(plant_context),
                               np.zeros(4), atol=1e-12)


@pytest.mark.parametrize("q_dot", [(0.0, 0.0), (0.01, -0.02), (1.0, -3.0), (-0.2, 0.05)])
def test_actuator_friction_block_is_the_model_friction(q_dot):
    block = FiveBarActuatorFriction(robot=PAPER)
    block.set_name("friction")
    context = block.CreateDefaultContext()
    tau = np.array([0.3, -0.2])
    block.GetInputPort("actuation").FixValue(context, tau)
    block.GetInputPort("joint_state").FixValue(context, [1.0, 2.0, *q_dot])
    friction = PAPER.friction_torque(np.array(q_dot))
    np.testing.assert_allclose(block.GetOutputPort("friction_torque").Eval(context), friction)
    np.testing.assert_allclose(block.GetOutputPort("net_actuation").Eval(context),
                               tau - friction)


def test_joint_configuration_velocities_are_consistent_with_finite_differences():
    x, x_dot, h = np.array([0.02, 0.1]), np.array([0.15, -0.05]), 1e-6
    now = multibody_joint_configuration(robot=ASYMMETRIC, end_effector_position=x,
                                        end_effector_velocity=x_dot)
    later = multibody_joint_configuration(robot=ASYMMETRIC, end_effector_position=x + h * x_dot)
    earlier = multibody_joint_configuration(robot=ASYMMETRIC,
                                            end_effector_position=x - h * x_dot)
    for joint, (_, rate) in now.items():
        difference = math.remainder(later[joint][0] - earlier[joint][0], 2 * math.pi)
        assert rate == pytest.approx(difference / (2 * h), rel=1e-6, abs=1e-9)


# ----------------------------------------------------------------- same torques, same motion
OPEN_LOOP_CASES = {
    # name: (robot, leg, bound on the max end-effector difference at 1 ms [m])
    "paper_upper_mode": (PAPER, Leg(start=(0.0, 0.15), end=(0.03, 0.11), duration=0.5), 2.5e-4),
    "paper_lower_mode": (PAPER, Leg(start=(0.0, 0.02), end=(0.03, 0.04), duration=0.5), 2.5e-4),
    "asymmetric": (ASYMMETRIC, Leg(start=(0.0, 0.15), end=(-0.03, 0.12), duration=0.5), 2.5e-4),
    # Without friction the difference is 10× smaller: most of it comes from the
    # friction torque being evaluated on the velocity at the start of each step.
    "paper_frictionless": (FRICTIONLESS, Leg(start=(0.0, 0.15), end=(0.03, 0.11),
                                             duration=0.5), 3e-5),
    # The vertical five-bar: real distal links, gravity in the plane, viscous friction;
    # its load as a point mass welded to the tip, or as a sphere on a bearing. Within the
    # paper's bound below the locus; above it, open loop, the robot holds an unstable
    # equilibrium (gravity), which amplifies the first-order step error tenfold during the
    # hold (still first order in the step: the ratio check below).
    "vertical": (VERTICAL, Leg(start=(0.06, 0.16), end=(0.09, 0.13), duration=0.5), 2.5e-4),
    "vertical_sphere_load": (VERTICAL, Leg(start=(0.06, 0.16), end=(0.03, 0.13), duration=0.5),
                             2.5e-4),
    "vertical_upper_unstable": (VERTICAL, Leg(start=(0.06, 0.25), end=(0.09, 0.21),
                                              duration=0.5), 3e-3),
}
LOAD_RADIUS = {"vertical_sphere_load": VERTICAL_LOAD_RADIUS}
# Below the locus the vertical robot's difference is ten times smaller than the paper's and
# converges more slowly than first order at these steps (a part of it does not shrink
# with the step: the compliant constraint and the explicit friction); it still shrinks.
MIN_CONVERGENCE_RATIO = {"vertical": 1.25, "vertical_sphere_load": 1.25}
HOLD = 0.1  # [s] simulated after the leg, at rest
BASE_TIME_STEP = 1e-3


def _torque_history(robot, trajectory):
    """Classical inverse dynamics (eq. 56) of the planned leg, as a C² cubic spline in
    time: the one torque history τ(t) both plants receive."""
    knots = np.linspace(0.0, trajectory.duration + HOLD, 301)
    torques = np.array([robot.inverse_dynamics(*trajectory.cartesian(t)) for t in knots]).T
    return PiecewisePolynomial.CubicWithContinuousSecondDerivatives(knots, torques)


def _analytic_motion(robot, torque, start, duration):
    def derivatives(t, state):
        return np.concatenate([state[2:], robot.forward_dynamics(state[:2], state[2:],
                                                                  torque.value(t).ravel())])
    solution = solve_ivp(derivatives, (0.0, duration), [*start, 0.0, 0.0], method="DOP853",
                         rtol=1e-11, atol=1e-13, dense_output=True)
    assert solution.success, solution.message
    return solution.sol


def _multibody_motion(robot, torque, start, duration, time_step, load_radius=None):
    builder = DiagramBuilder()
    plant = builder.AddSystem(build_multibody_five_bar(
        robot=robot, time_step=time_step, initial_end_effector_position=start,
        load_radius=load_radius))
    source = builder.AddSystem(TrajectorySource(torque))
    source.set_name("torque_history")
    builder.Connect(source.get_output_port(), plant.GetInputPort("actuation"))
    logger = LogVectorOutput(plant.GetOutputPort("end_effector_state"), builder,
                             publish_period=time_step)
    logger.set_name("end_effector_logger")
    diagram = builder.Build()
    diagram.set_name("open_loop")
    simulator = Simulator(diagram)
    closure_errors = []

    def monitor(context):
        closure_errors.append(loop_closure_error(multibody_five_bar=plant,
                                                 root_context=context, robot=robot))
        return EventStatus.Succeeded()

    simulator.set_monitor(monitor)
    simulator.AdvanceTo(duration)
    log = logger.FindLog(simulator.get_context())
    return log.sample_times(), log.data(), max(closure_errors)


@pytest.mark.parametrize("case", list(OPEN_LOOP_CASES))
def test_same_torque_history_gives_the_same_motion_as_the_analytic_plant(case):
    robot, leg, bound = OPEN_LOOP_CASES[case]
    trajectory = CrossingTrajectory(robot, [leg])
    duration = trajectory.duration + HOLD
    torque = _torque_history(robot, trajectory)
    analytic = _analytic_motion(robot, torque, leg.start, duration)

    # The oracle itself: open loop, the analytic plant follows the plan it was computed for.
    plan_times = np.linspace(0.0, duration, 200)
    planned = np.array([trajectory.position(t) for t in plan_times]).T
    assert np.abs(analytic(plan_times)[:2] - planned).max() < 2e-6

    differences, closures = {}, {}
    for time_step in (BASE_TIME_STEP, BASE_TIME_STEP / 2):
        times, states, closures[time_step] = _multibody_motion(
            robot, torque, leg.start, duration, time_step, LOAD_RADIUS.get(case))
        reference = analytic(times)
        differences[time_step] = np.linalg.norm(states[:2] - reference[:2], axis=0).max()
    coarse, fine = differences[BASE_TIME_STEP], differences[BASE_TIME_STEP / 2]
    print(f"\n{case}: max |x_MBP − x_analytic| = {coarse * 1e6:.1f} µm at 1 ms, "
          f"{fine * 1e6:.1f} µm at 0.5 ms; max loop-closure error "
          f"{closures[BASE_TIME_STEP] * 1e6:.3f} µm at 1 ms")
    assert coarse < bound, (coarse, fine)
    # First-order convergence in the time step: the difference is the discrete plant's
    # integration error, not a difference of model.
    assert MIN_CONVERGENCE_RATIO.get(case, 1.6) < coarse / fine < 2.5
    # The ball constraint is compliant; its error goes as the time step squared.
    assert closures[BASE_TIME_STEP] < 1e-5
    assert closures[BASE_TIME_STEP] / closures[BASE_TIME_STEP / 2] > 3.0


# ----------------------------------------------------------------- against the analytic block
def _simulate(plant_system, torque, duration, log_period):
    builder = DiagramBuilder()
    plant = builder.AddSystem(plant_system)
    source = builder.AddSystem(TrajectorySource(torque))
    source.set_name("torque_history")
    builder.Connect(source.get_output_port(), plant.GetInputPort("actuation"))
    loggers = {}
    for port in ("joint_state", "end_effector_state", "assembly_mode"):
        loggers[port] = LogVectorOutput(plant.GetOutputPort(port), builder,
                                        publish_period=log_period)
        loggers[port].set_name(f"log_{port}")
    diagram = builder.Build()
    diagram.set_name("open_loop")
    simulator = Simulator(diagram)
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(1e-9)
    integrator.set_maximum_step_size(1e-3)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    logs = {port: logger.FindLog(context) for port, logger in loggers.items()}
    return logs["joint_state"].sample_times(), {port: log.data() for port, log in logs.items()}


def test_ports_and_open_loop_motion_agree_with_the_analytic_plant_block():
    robot, leg, bound = OPEN_LOOP_CASES["paper_upper_mode"]
    analytic_block = FiveBarPlant(robot=robot, initial_end_effector_position=leg.start)
    analytic_block.set_name("analytic_plant")
    multibody = build_multibody_five_bar(robot=robot, initial_end_effector_position=leg.start)
    for kind in ("input", "output"):
        count = getattr(analytic_block, f"num_{kind}_ports")()
        ports = [getattr(analytic_block, f"get_{kind}_port")(i) for i in range(count)]
        for port in ports:
            other = getattr(multibody, f"Get{kind.capitalize()}Port")(port.get_name())
            assert other.size() == port.size(), port.get_name()
        assert getattr(multibody, f"num_{kind}_ports")() == count

    trajectory = CrossingTrajectory(robot, [leg])
    duration = trajectory.duration + HOLD
    torque = _torque_history(robot, trajectory)
    times, analytic = _simulate(analytic_block, torque, duration, BASE_TIME_STEP)
    times_mbp, multibody_logs = _simulate(multibody, torque, duration, BASE_TIME_STEP)
    np.testing.assert_allclose(times_mbp, times)
    end_effector = np.linalg.norm(multibody_logs["end_effector_state"][:2]
                                  - analytic["end_effector_state"][:2], axis=0)
    joints = np.abs(multibody_logs["joint_state"][:2] - analytic["joint_state"][:2])
    assert end_effector.max() < bound
    assert joints.max() < 50 * bound  # [rad]: |∂q/∂x| is a few tens of rad/m here
    np.testing.assert_array_equal(multibody_logs["assembly_mode"], analytic["assembly_mode"])


@pytest.mark.parametrize("contact_approximation", ["sap", "similar", "lagged"])
def test_every_sap_family_solver_closes_the_loop(contact_approximation):
    robot, leg, bound = OPEN_LOOP_CASES["paper_upper_mode"]
    trajectory = CrossingTrajectory(robot, [leg])
    torque = _torque_history(robot, trajectory)
    diagram = build_multibody_five_bar(robot=robot, initial_end_effector_position=leg.start,
                                       contact_approximation=contact_approximation)
    times, logs = _simulate(diagram, torque, trajectory.duration, BASE_TIME_STEP)
    planned = np.array([trajectory.position(t) for t in times]).T
    assert np.linalg.norm(logs["end_effector_state"][:2] - planned, axis=0).max() < bound
    # The loop seen through the outputs: the reported x (tip of distal 1) lies on the
    # circle of radius l2_2 around elbow 2 of the reported q.
    x, q = logs["end_effector_state"][:2].T, logs["joint_state"][:2].T
    residual = [abs(np.linalg.norm(xk - robot.elbows(qk)[1]) - robot.distal_lengths[1])
                for xk, qk in zip(x, q, strict=True)]
    assert max(residual) < 1e-5
