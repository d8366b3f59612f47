"""The per-tick shortcuts give the values of the code they stand for: the float kernels
(compiled by Numba) against their AutoDiffXd route, the dynamics' cos q, sin q without the
inverse geometry's angles, the signals derived after the run instead of logged from their
ports, the pass-through wiring, and the opt-in fixed-step integrator."""

import importlib.util
import os

import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd

from blocks.five_bar_plant import FiveBarPlant
from blocks.joint_encoder import JointEncoder
from diagrams.closed_loop import configure_simulator
from diagrams.five_bar_diagram import DERIVED_SIGNALS, LOGGED_SIGNALS, build_five_bar_diagram
from diagrams.simulation import simulate
from models.compiled import COMPILED, float_kernel
from models.config.scenario import ScenarioError, load_scenario
from models.control.computed_torque import CONTROLLER_KINDS, five_bar_torque
from models.estimation.forward_geometry import (
    end_effector_estimate,
    end_effector_velocity_estimate,
    select_branch,
)
from models.mechanisms.five_bar import FiveBar, end_effector_acceleration_kernel
from models.scalar import value_of

ROBOTS = {"paper": FiveBar.paper_prototype(), "vertical": FiveBar.vertical_prototype()}


def _reachable_states(robot, count, rng):
    (a1x, _), (a2x, _) = robot.base_joints
    reach = max(robot.proximal_lengths) + max(robot.distal_lengths)
    states = []
    while len(states) < count:
        x = np.array([rng.uniform(a1x - reach, a2x + reach), rng.uniform(0.005, reach)])
        if robot.is_reachable(x) and robot.type1_proximity(x) > 1e-2:
            states.append((x, rng.normal(scale=0.3, size=2), rng.normal(scale=1.0, size=2)))
    return states


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_directions_are_the_cosines_and_sines_of_the_inverse_geometry(name):
    robot = ROBOTS[name]
    for x, _, _ in _reachable_states(robot, 300, np.random.default_rng(16)):
        q = robot.inverse_geometry(x)
        expected = [np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])]
        np.testing.assert_allclose(robot._joint_directions(*x.tolist()), expected,
                                   rtol=0.0, atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_forward_dynamics_on_floats_and_autodiff_agree(name):
    robot = ROBOTS[name]
    for x, x_dot, tau in _reachable_states(robot, 100, np.random.default_rng(17)):
        on_floats = robot.forward_dynamics(x.tolist(), x_dot.tolist(), tau.tolist())
        generic = robot.forward_dynamics(*(np.array([AutoDiffXd(v) for v in vector])
                                           for vector in (x, x_dot, tau)))
        scale = max(1.0, float(np.max(np.abs(on_floats))))
        np.testing.assert_allclose([value_of(v) for v in generic], on_floats, rtol=0.0,
                                   atol=1e-12 * scale)


@pytest.mark.parametrize("name", ROBOTS)
def test_det_a_on_arrays_equals_det_a_row_by_row(name):
    robot = ROBOTS[name]
    states = _reachable_states(robot, 300, np.random.default_rng(18))
    x = np.array([state[0] for state in states])
    expected = [robot.det_A(point) for point in x]
    np.testing.assert_array_equal(robot.det_A_samples(x), expected)  # the same floats
    q = np.array([robot.inverse_geometry(point) for point in x])
    np.testing.assert_array_equal(robot.det_A_samples(x, q), [
        robot.det_A(point, angles) for point, angles in zip(x, q, strict=True)])
    with pytest.raises(ValueError, match="out of reach of arm"):
        robot.det_A_samples(np.vstack([x[:3], [[0.0, 0.5]]]))


def test_memoized_references_are_the_plan_and_read_only():
    setup = load_scenario().validate()
    plan = setup.trajectory
    t = 0.3217
    assert plan.reference_table(t) is plan.reference_table(t)  # evaluated once
    first = plan.references(t)
    x, x_dot, x_ddot = plan.cartesian(t)
    q, q_dot, q_ddot = setup.robot.joint_motion(x, x_dot, x_ddot)
    for memoized, fresh in zip(first, (x, x_dot, x_ddot, q, q_dot, q_ddot), strict=True):
        np.testing.assert_array_equal(memoized, fresh)
        with pytest.raises(ValueError, match="read-only"):
            memoized[0] = 0.0
    for t in (-0.5, 0.0, plan.duration, plan.duration + 1.0):  # at rest before and after
        x, x_dot, x_ddot = plan.cartesian(t)
        np.testing.assert_array_equal(plan.reference_table(t)[:3], [x, x_dot, x_ddot])
        np.testing.assert_array_equal(plan.reference_table(t)[3:],
                                      setup.robot.joint_motion(x, x_dot, x_ddot))


@pytest.mark.parametrize("name", ROBOTS)
def test_joint_motion_on_floats_and_autodiff_agree(name):
    robot = ROBOTS[name]
    for x, x_dot, x_ddot in _reachable_states(robot, 100, np.random.default_rng(19)):
        on_floats = robot.joint_motion(x, x_dot, x_ddot)
        generic = robot.joint_motion(*(np.array([AutoDiffXd(v) for v in vector])
                                       for vector in (x, x_dot, x_ddot)))
        for floats, autodiff in zip(on_floats, generic, strict=True):
            scale = max(1.0, float(np.max(np.abs(floats))))
            np.testing.assert_allclose([value_of(v) for v in autodiff], floats, rtol=0.0,
                                       atol=1e-12 * scale)
        np.testing.assert_allclose(on_floats[0], robot.inverse_geometry(x), rtol=0.0,
                                   atol=1e-15)


@pytest.mark.parametrize("smoothing", [None, 0.0, 0.05])
@pytest.mark.parametrize("name", ROBOTS)
def test_friction_on_floats_and_autodiff_agree(name, smoothing):
    """The friction's float route (the metrics' feed-forward over a log) against its
    generic one, both signs, zero and the smoothed band."""
    robot = ROBOTS[name]
    rates = np.random.default_rng(5).normal(scale=0.5, size=(200, 2))
    rates[:3] = [(0.0, 0.0), (1e-4, -1e-4), (-2.0, 3.0)]
    for qd0, qd1 in rates.tolist():
        on_floats = robot.friction_scalars(qd0, qd1, smoothing)
        assert all(type(v) is float for v in on_floats)
        generic = robot.friction_scalars(AutoDiffXd(qd0), AutoDiffXd(qd1), smoothing)
        np.testing.assert_allclose([value_of(v) for v in generic], on_floats, rtol=0.0,
                                   atol=1e-12)


@pytest.mark.parametrize("name", ROBOTS)
def test_estimator_kernels_on_floats_and_autodiff_agree(name):
    """Forward geometry and the velocity estimate, at random states and near the locus
    (where σ blends in the reference's kernel component)."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(21)
    for x, x_dot, reference in _reachable_states(robot, 100, rng):
        q = robot.inverse_geometry(x)
        on_floats = robot.forward_geometry_scalars(*q.tolist())
        generic = robot.forward_geometry_scalars(*(AutoDiffXd(v) for v in q))
        assert on_floats[4] is generic[4]
        np.testing.assert_allclose([value_of(v) for v in generic[:4]], on_floats[:4],
                                   rtol=0.0, atol=1e-14)
        q_dot = robot.joint_velocity(x, q, x_dot)
        for epsilon in (0.05, 0.3, 0.49):  # σ = 1, blended and 0 somewhere in the sample
            floats, sigma = end_effector_velocity_estimate(robot, x, q, q_dot, reference,
                                                           epsilon)
            autodiff, sigma_ad = end_effector_velocity_estimate(
                robot, *(np.array([AutoDiffXd(v) for v in vector])
                         for vector in (x, q, q_dot, reference)), epsilon)
            assert value_of(sigma_ad) == pytest.approx(sigma, abs=1e-14)
            scale = max(1.0, float(np.max(np.abs(floats))))
            np.testing.assert_allclose([value_of(v) for v in autodiff], floats, rtol=0.0,
                                       atol=1e-12 * scale)
            # The estimator's fused kernel: the two calls it stands for, bit for bit on
            # floats, and its AutoDiffXd route, from a prediction on either side.
            for prediction in (x, x + rng.normal(scale=0.05, size=2)):
                choice = select_branch(robot, q, prediction)
                fused = end_effector_estimate(robot, q, q_dot, prediction, reference, epsilon)
                velocity, _ = end_effector_velocity_estimate(robot, choice.position, q, q_dot,
                                                             reference, epsilon)
                assert fused == (*choice.position.tolist(), *velocity.tolist(),
                                 float(choice.assembly_mode), choice.separation)
                generic = end_effector_estimate(
                    robot, *(np.array([AutoDiffXd(v) for v in vector])
                             for vector in (q, q_dot)), prediction, reference, epsilon)
                np.testing.assert_allclose([value_of(v) for v in generic], fused, rtol=0.0,
                                           atol=1e-12 * scale)


@pytest.mark.parametrize("kind", CONTROLLER_KINDS)
@pytest.mark.parametrize("name", ROBOTS)
def test_computed_torque_on_floats_and_autodiff_agree(name, kind):
    """The law's kernel, compiled on floats and run as written on AutoDiffXd, at random
    states and on the paper's plan through the locus (σ, σ_s in (0, 1) and 0)."""
    robot = ROBOTS[name]
    rng = np.random.default_rng(20)
    states = [(x, x_dot, robot.inverse_geometry(x), rng.normal(size=2), rng.normal(size=2))
              for x, x_dot, _ in _reachable_states(robot, 60, rng)]
    if name == "paper":
        plan = load_scenario().validate().trajectory
        for t in np.linspace(*plan.crossings[0].window, 25):
            x, x_dot, _ = plan.cartesian(t)
            states.append((x, x_dot, robot.inverse_geometry(x), rng.normal(size=2),
                           rng.normal(size=2)))
    for x, x_dot, q, u, q_dot_d in states:
        arguments = dict(x=x, x_dot=x_dot, q=q, q_dot=robot.joint_velocity(x, q, x_dot),
                         u=u, q_dot_d=q_dot_d, epsilon=0.1, epsilon_s=0.05)
        on_floats = five_bar_torque(robot, kind=kind, **arguments)
        generic = five_bar_torque(robot, kind=kind, **{
            key: (np.array([AutoDiffXd(v) for v in value]) if key[0] in "xqu" else value)
            for key, value in arguments.items()})
        for field, floats in on_floats._asdict().items():
            if floats is None:
                assert getattr(generic, field) is None
                continue
            floats = np.atleast_1d(np.asarray(floats, dtype=float))
            autodiff = np.array([value_of(v) for v in np.atleast_1d(getattr(generic, field))])
            scale = max(1.0, float(np.nanmax(np.abs(floats)))) if np.isfinite(
                floats).any() else 1.0
            np.testing.assert_allclose(autodiff, floats, rtol=0.0, atol=1e-12 * scale,
                                       err_msg=f"{field} at x = {x}")


def test_out_of_reach_is_still_refused_by_the_dynamics():
    with pytest.raises(ValueError, match="out of reach of arm"):
        ROBOTS["paper"].forward_dynamics([0.0, 0.5], [0.0, 0.0], [0.0, 0.0])


@pytest.fixture(scope="module")
def paper_run():
    return simulate(load_scenario(data="simulation: {duration: 0.6}\n").validate())


def test_derived_signals_equal_the_ports_they_replace(paper_run):
    assert not set(DERIVED_SIGNALS) & set(LOGGED_SIGNALS)
    log, setup = paper_run.log, paper_run.setup
    plant = FiveBarPlant(robot=setup.robot)
    context = plant.CreateDefaultContext()
    source = paper_run.closed_loop.subsystem("trajectory_source")
    source_context = source.CreateDefaultContext()
    modes = []
    for t, state in zip(log["t"], log["end_effector_state"], strict=True):
        context.SetContinuousState(state)
        source_context.SetTime(t)
        modes.append((plant.GetOutputPort("assembly_mode").Eval(context)[0],
                      source.GetOutputPort("planned_assembly_mode").Eval(source_context)[0]))
    np.testing.assert_array_equal(log["assembly_mode"][:, 0], [m for m, _ in modes])
    np.testing.assert_array_equal(log["planned_assembly_mode"][:, 0], [p for _, p in modes])
    assert set(np.unique(log["assembly_mode"])) == {-1.0, 1.0}  # it crossed
    # The references: the loop's source is sampled (its ports hold the coming sample
    # once a sample's updates are done); the log has the plan's at each sample time,
    # what a continuous source's ports give there.
    assert source.period == setup.period > 0.0
    continuous = type(source)(trajectory=setup.trajectory)
    continuous_context = continuous.CreateDefaultContext()
    for name in ("desired_state", "desired_acceleration", "desired_end_effector_state"):
        values = []
        for t in log["t"]:
            continuous_context.SetTime(t)
            values.append(continuous.GetOutputPort(name).Eval(continuous_context))
        np.testing.assert_array_equal(log[name], values, err_msg=name)


def test_an_ideal_encoder_is_wired_around_and_logs_the_joint_state(paper_run):
    np.testing.assert_array_equal(paper_run.log["measured_joint_state"],
                                  paper_run.log["joint_state"])
    assert JointEncoder().is_pass_through
    assert not JointEncoder(offsets=(1e-3, 0.0)).is_pass_through
    assert not JointEncoder(counts_per_revolution=4096).is_pass_through


def test_fixed_step_integrates_at_the_control_period():
    scenario = load_scenario(data="simulation: {fixed_step: true, duration: 0.2}\n")
    setup = scenario.validate()
    config = setup.simulation.simulator_config(setup.period)
    assert not config.use_error_control
    assert config.max_step_size == pytest.approx(setup.period, rel=1e-5)
    simulator = configure_simulator(build_five_bar_diagram(setup))
    simulator.AdvanceTo(0.2)
    assert simulator.get_integrator().get_num_steps_taken() == 200  # one per period


@pytest.mark.parametrize("text, message", [
    ("simulation: {fixed_step: 1}\n", r"simulation\.fixed_step = 1 must be true or false"),
    ("controller: {period: 0.0}\nsimulation: {fixed_step: true}\n",
     r"simulation\.fixed_step = true needs a sampled controller"),
])
def test_fixed_step_is_checked(text, message):
    with pytest.raises(ScenarioError, match=message):
        load_scenario(data=text).validate()


def test_float_kernels_are_compiled_exactly_when_numba_is_installed():
    on_floats = float_kernel(end_effector_acceleration_kernel)
    disabled = os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0")
    assert COMPILED == (importlib.util.find_spec("numba") is not None and not disabled)
    assert (type(on_floats).__name__ == "CPUDispatcher") == COMPILED
    assert on_floats.__doc__ == end_effector_acceleration_kernel.__doc__
