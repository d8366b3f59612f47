"""Trajectory source, encoder and estimator blocks against the model library."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource, ZeroOrderHold
from pydrake.trajectories import PiecewisePolynomial

from blocks.joint_encoder import JointEncoder
from blocks.state_estimator import FiveBarStateEstimator
from blocks.trajectory_source import FiveBarTrajectorySource
from models.estimation.forward_geometry import select_branch
from models.mechanisms.five_bar import FiveBar
from models.planning.trajectory import paper_trajectory

ROBOT = FiveBar.paper_prototype()
TRAJECTORY = paper_trajectory(ROBOT)


@pytest.mark.parametrize("t", [0.0, 0.2, 0.3486, 0.7, 1.2, 2.0])
def test_trajectory_source_outputs_equal_the_plan(t):
    source = FiveBarTrajectorySource(trajectory=TRAJECTORY)
    context = source.CreateDefaultContext()
    context.SetTime(t)
    q, q_dot, q_ddot = TRAJECTORY.joint(t)
    x, x_dot, x_ddot = TRAJECTORY.cartesian(t)
    np.testing.assert_allclose(source.GetOutputPort("desired_state").Eval(context),
                               np.concatenate([q, q_dot]), rtol=1e-14)
    np.testing.assert_allclose(source.GetOutputPort("desired_acceleration").Eval(context), q_ddot)
    np.testing.assert_allclose(source.GetOutputPort("desired_end_effector_state").Eval(context),
                               np.concatenate([x, x_dot]))
    np.testing.assert_allclose(
        source.GetOutputPort("desired_end_effector_acceleration").Eval(context), x_ddot)
    mode = source.GetOutputPort("planned_assembly_mode").Eval(context)[0]
    flips = sum(tc <= t for tc in TRAJECTORY.crossing_times)
    assert mode == TRAJECTORY.initial_assembly_mode * (-1) ** flips


def _held_references(period, source_period, port, duration=0.8):
    """``port`` of a source (``source_period``) read by Drake's ZeroOrderHold at
    ``period``: what a sampled consumer sees; returns (times, values)."""
    builder = DiagramBuilder()
    source = builder.AddNamedSystem("trajectory_source", FiveBarTrajectorySource(
        trajectory=TRAJECTORY, period=source_period))
    size = source.GetOutputPort(port).size()
    hold = builder.AddNamedSystem("hold", ZeroOrderHold(period, size))
    builder.Connect(source.GetOutputPort(port), hold.get_input_port())
    logger = LogVectorOutput(hold.get_output_port(), builder, period)
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(duration)
    log = logger.FindLog(simulator.get_context())
    return log.sample_times(), log.data().T


@pytest.mark.parametrize("port", ["desired_state", "desired_acceleration",
                                  "desired_end_effector_state",
                                  "desired_end_effector_acceleration"])
@pytest.mark.parametrize("period", [0.001, 0.0007])
def test_sampled_source_gives_a_sampled_reader_the_continuous_references(port, period):
    # Two routes: the continuous source (a function of time) and the sampled one (state
    # prepared one sample ahead), each read by Drake's own ZeroOrderHold at its samples.
    # They must agree bit for bit, through both crossings and past round-off in k·T.
    times, continuous = _held_references(period, 0.0, port)
    sampled_times, sampled = _held_references(period, period, port)
    np.testing.assert_array_equal(sampled_times, times)
    np.testing.assert_array_equal(sampled, continuous)
    assert np.ptp(continuous, axis=0).max() > 0.0  # the references do move


def test_sampled_source_holds_the_coming_sample_between_samples():
    period = 0.001
    source = FiveBarTrajectorySource(trajectory=TRAJECTORY, period=period)
    simulator = Simulator(source)
    simulator.AdvanceTo(0.3005)  # after the update at 0.300: holds the reference of 0.301
    context = simulator.get_context()
    q, q_dot, _ = TRAJECTORY.joint(0.301)
    np.testing.assert_array_equal(source.GetOutputPort("desired_state").Eval(context),
                                  np.concatenate([q, q_dot]))
    assert source.desired_state_at(0.3005) == TRAJECTORY.reference_table(0.3005)[3:5] \
        .reshape(4).tolist()
    # The default (before initialization) is the reference at t = 0.
    default = source.CreateDefaultContext()
    q0, q0_dot, q0_ddot = TRAJECTORY.joint(0.0)
    np.testing.assert_array_equal(source.GetOutputPort("desired_state").Eval(default),
                                  np.concatenate([q0, q0_dot]))
    np.testing.assert_array_equal(source.GetOutputPort("desired_acceleration").Eval(default),
                                  q0_ddot)


def test_sampled_source_is_refused_a_bad_period():
    with pytest.raises(ValueError, match="period must be ≥ 0 s"):
        FiveBarTrajectorySource(trajectory=TRAJECTORY, period=-0.001)


def _ramp_encoder_log(counts, delay, period=0.001, rate=(0.37, -0.21)):
    """Encoder driven by a joint ramp q(t) = q0 + rate·t; returns (times, log)."""
    builder = DiagramBuilder()
    times = np.array([0.0, 1.0])
    q0 = np.array([1.0, 2.0])
    values = np.column_stack([np.concatenate([q0, rate]),
                              np.concatenate([q0 + np.asarray(rate), rate])])
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.FirstOrderHold(times, values)))
    source.set_name("ramp")
    encoder = builder.AddSystem(JointEncoder(period=period, counts_per_revolution=counts,
                                             delay_samples=delay,
                                             initial_joint_state=(*q0, *rate)))
    encoder.set_name("encoder")
    builder.Connect(source.get_output_port(), encoder.GetInputPort("joint_state"))
    logger = LogVectorOutput(encoder.GetOutputPort("measured_joint_state"), builder, period)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(0.05)
    log = logger.FindLog(simulator.get_context())
    return log.sample_times(), log.data().T, q0, np.asarray(rate)


@pytest.mark.parametrize("counts", [0, 2**12, 2**17])
@pytest.mark.parametrize("delay", [0, 1, 3])
def test_encoder_quantizes_delays_and_differentiates(counts, delay):
    period = 0.001
    t, measured, q0, rate = _ramp_encoder_log(counts, delay, period)
    later = t >= (delay + 1) * period + 1e-9
    true_q = q0 + np.outer(t - delay * period, rate)
    step = 2 * np.pi / counts if counts else 0.0
    np.testing.assert_allclose(measured[later, :2], true_q[later], atol=step / 2 + 1e-12)
    if counts:
        ratio = measured[:, :2] / step
        np.testing.assert_allclose(ratio, np.round(ratio), atol=1e-9)
        # Backward difference: within one count per period of the true rate.
        np.testing.assert_allclose(measured[later, 2:], np.tile(rate, (later.sum(), 1)),
                                   atol=step / period + 1e-9)
    else:
        np.testing.assert_allclose(measured[later, 2:], np.tile(rate, (later.sum(), 1)))


def _estimator_along_plan(period=0.001, duration=1.4, kernel_velocity="held"):
    """The estimator fed with the planned joint state (a robot tracking perfectly)."""
    builder = DiagramBuilder()
    source = builder.AddSystem(FiveBarTrajectorySource(trajectory=TRAJECTORY))
    source.set_name("trajectory_source")
    estimator = builder.AddSystem(FiveBarStateEstimator(
        robot=ROBOT, period=period, initial_assembly_mode=TRAJECTORY.initial_assembly_mode,
        initial_end_effector_position=TRAJECTORY.position(0.0), kernel_velocity=kernel_velocity))
    estimator.set_name("state_estimator")
    builder.Connect(source.GetOutputPort("desired_state"),
                    estimator.GetInputPort("measured_joint_state"))
    builder.Connect(source.GetOutputPort("desired_end_effector_state"),
                    estimator.GetInputPort("desired_end_effector_state"))
    loggers = {name: LogVectorOutput(port, builder, period) for name, port in [
        ("estimate", estimator.GetOutputPort("estimated_end_effector_state")),
        ("mode", estimator.GetOutputPort("assembly_mode")),
        ("desired", source.GetOutputPort("desired_end_effector_state")),
        ("planned_mode", source.GetOutputPort("planned_assembly_mode"))]}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    context = simulator.get_context()
    logs = {name: logger.FindLog(context).data().T for name, logger in loggers.items()}
    logs["t"] = loggers["mode"].FindLog(context).sample_times()
    logs["memory_mode"] = estimator.remembered_assembly_mode(
        estimator.GetMyContextFromRoot(context))
    return logs


@pytest.mark.slow
@pytest.mark.parametrize("kernel_velocity", ["held", "desired"])
def test_estimator_follows_the_robot_through_both_crossings(kernel_velocity):
    logs = _estimator_along_plan(kernel_velocity=kernel_velocity)
    t = logs["t"]
    far = np.array([min(abs(tc - s) for tc in TRAJECTORY.crossing_times) > 0.01 for s in t])
    np.testing.assert_allclose(logs["estimate"][far, :2], logs["desired"][far, :2], atol=1e-9)
    observable = np.array([ROBOT.type2_measures(x, ROBOT.inverse_geometry(x)).inverse_condition
                           > 0.2 for x in logs["desired"][:, :2]])
    # Where σ = 1 the velocity is −A⁻¹Bq̇ exactly; in the band the kernel component comes
    # from the desired velocity (exact here) or is held from the last observable sample
    # (off by at most the acceleration times the time spent in the band).
    np.testing.assert_allclose(logs["estimate"][observable, 2:], logs["desired"][observable, 2:],
                               atol=1e-7)
    tolerance = 1e-7 if kernel_velocity == "desired" else 0.05 * 0.03
    np.testing.assert_allclose(logs["estimate"][far, 2:], logs["desired"][far, 2:],
                               atol=tolerance)
    np.testing.assert_array_equal(logs["mode"][far, 0], logs["planned_mode"][far, 0])
    # Near the locus the estimate stays close (FGM conditioning), never NaN.
    assert np.all(np.isfinite(logs["estimate"]))
    assert np.max(np.linalg.norm(logs["estimate"][:, :2] - logs["desired"][:, :2], axis=1)) < 1e-4
    assert logs["memory_mode"] == TRAJECTORY.assembly_mode(1.4)


def test_nearest_previous_estimate_would_mirror_at_the_crossing():
    """The failure the prediction-based choice avoids: nearest-previous-estimate mirrors back."""
    times = np.arange(0.25, 0.45, 0.001)
    x_prev = TRAJECTORY.position(times[0])
    naive_modes = []
    for t in times:
        q = TRAJECTORY.joint(t)[0]
        x_prev, mode, _, _ = select_branch(ROBOT, q, x_prev)
        naive_modes.append(mode)
    assert naive_modes[0] == naive_modes[-1] == TRAJECTORY.initial_assembly_mode
    assert TRAJECTORY.assembly_mode(times[-1]) == -TRAJECTORY.initial_assembly_mode


@pytest.mark.parametrize("period", [0.0, 0.001])
def test_estimator_away_from_the_locus_is_the_exact_forward_model(period):
    x, x_dot = np.array([0.01, 0.12]), np.array([0.2, -0.1])
    q = ROBOT.inverse_geometry(x)
    q_dot = ROBOT.joint_velocity(x, q, x_dot)
    estimator = FiveBarStateEstimator(robot=ROBOT, period=period,
                                      initial_assembly_mode=ROBOT.assembly_mode(x),
                                      initial_end_effector_position=x)
    context = estimator.CreateDefaultContext()
    estimator.GetInputPort("measured_joint_state").FixValue(context, np.concatenate([q, q_dot]))
    estimator.GetInputPort("desired_end_effector_state").FixValue(
        context, np.concatenate([x + 0.001, -x_dot]))  # wrong on purpose: unused here
    estimate = estimator.GetOutputPort("estimated_end_effector_state").Eval(context)
    np.testing.assert_allclose(estimate[:2], x, atol=1e-12)
    np.testing.assert_allclose(estimate[2:], ROBOT.end_effector_velocity(x, q, q_dot), rtol=1e-10)
    np.testing.assert_array_equal(estimator.GetOutputPort("estimated_state").Eval(context),
                                  np.concatenate([q, q_dot]))


def test_estimator_clamps_circles_that_miss_each_other():
    crossing = TRAJECTORY.crossings[0]
    q = ROBOT.inverse_geometry(crossing.locus_point) + np.array([0.002, -0.002])  # elbows apart
    _, _, clamped = ROBOT.forward_geometry_branches(q)
    assert clamped
    estimator = FiveBarStateEstimator(robot=ROBOT, period=0.0)
    context = estimator.CreateDefaultContext()
    estimator.GetInputPort("measured_joint_state").FixValue(context, [*q, 0.1, -0.1])
    estimator.GetInputPort("desired_end_effector_state").FixValue(
        context, [*crossing.locus_point, *crossing.velocity])
    estimate = estimator.GetOutputPort("estimated_end_effector_state").Eval(context)
    assert np.all(np.isfinite(estimate))
    assert np.linalg.norm(estimate[:2] - crossing.locus_point) < 1e-3
    # At σ = 0 the kernel component of the velocity is the desired one.
    kernel = ROBOT.type2_measures(estimate[:2], q).kernel_direction
    assert estimate[2:] @ kernel == pytest.approx(crossing.velocity @ kernel, abs=1e-12)


@pytest.mark.parametrize("kwargs, message", [
    (dict(initial_assembly_mode=0), "initial_assembly_mode"),
    (dict(period=-1.0), "period"),
    (dict(epsilon=0.7), "epsilon"),
])
def test_estimator_bad_configuration(kwargs, message):
    with pytest.raises(ValueError, match=message):
        FiveBarStateEstimator(robot=ROBOT, **kwargs)


@pytest.mark.parametrize("counts, delay", [(0, 2), (4096, 0), (4096, 2)])
def test_one_joint_encoder_is_the_two_joint_one_on_a_single_angle(counts, delay):
    """The slot's one-joint encoder against the two-joint encoder's first joint."""
    two = JointEncoder(period=0.01, counts_per_revolution=counts, delay_samples=delay,
                       initial_joint_state=(0.3, 0.0, 0.0, 0.0))
    one = JointEncoder(period=0.01, counts_per_revolution=counts, delay_samples=delay,
                       initial_joint_state=(0.3, 0.0), num_joints=1)
    outputs = []
    for system, width in ((two, 4), (one, 2)):
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
        samples = []
        for k in range(6):
            angle, rate = 0.3 + 0.011 * k, 1.1
            value = [angle, 0.0, rate, 0.0] if width == 4 else [angle, rate]
            system.GetInputPort("joint_state").FixValue(context, value)
            simulator.AdvanceTo(0.01 * k + 1e-6)
            measured = system.GetOutputPort("measured_joint_state").Eval(context)
            samples.append([measured[0], measured[width // 2]])
        outputs.append(np.array(samples))
    np.testing.assert_allclose(outputs[1], outputs[0], rtol=0, atol=1e-12)
    assert not np.allclose(outputs[1][:, 0], 0.3 + 0.011 * np.arange(6))  # it did act


@pytest.mark.parametrize("kwargs, message", [
    (dict(counts_per_revolution=-1), r"JointEncoder: counts_per_revolution = -1 must be an "
                                     r"integer ≥ 0"),
    (dict(delay_samples=1.5), r"JointEncoder: delay_samples = 1\.5 must be an integer ≥ 0"),
    (dict(period=float("nan")), r"JointEncoder: period = nan must be ≥ 0 s"),
    (dict(num_joints=0), "num_joints"),
    (dict(initial_joint_state=(0.0, 0.0)), "needs 4 entries"),
    (dict(period=0.0, delay_samples=1), "sampling period"),
])
def test_encoder_bad_configuration(kwargs, message):
    with pytest.raises(ValueError, match=message):
        JointEncoder(**kwargs)


@pytest.mark.parametrize("counts, delay", [(0, 0), (2**17, 0), (2**17, 1), (0, 2)])
def test_encoder_offsets_shift_the_measured_angles_only(counts, delay):
    """An encoder with zero offsets ``(a, b)`` reads what an exact encoder reads of the
    joint at ``q + (a, b)``: the same quantization, the same velocity (the offset is
    constant, its backward difference is zero). Oracle: the exact encoder on the shifted
    ramp."""
    offsets = (8.7e-4, -4.1e-4)  # ±0.05° and a bit

    def log(offsets, shift):
        builder = DiagramBuilder()
        times = np.array([0.0, 1.0])
        q0 = np.array([1.0, 2.0]) + np.asarray(shift)
        rate = np.array([0.37, -0.21])
        values = np.column_stack([np.concatenate([q0, rate]),
                                  np.concatenate([q0 + rate, rate])])
        source = builder.AddSystem(TrajectorySource(
            PiecewisePolynomial.FirstOrderHold(times, values)))
        encoder = builder.AddSystem(JointEncoder(
            period=0.001, counts_per_revolution=counts, delay_samples=delay,
            initial_joint_state=(*q0, *rate), offsets=offsets))
        builder.Connect(source.get_output_port(), encoder.GetInputPort("joint_state"))
        logger = LogVectorOutput(encoder.GetOutputPort("measured_joint_state"), builder, 0.001)
        simulator = Simulator(builder.Build())
        simulator.AdvanceTo(0.03)
        return logger.FindLog(simulator.get_context()).data().T

    with_offsets = log(offsets, (0.0, 0.0))
    shifted_exact = log((0.0, 0.0), offsets)
    np.testing.assert_allclose(with_offsets, shifted_exact, rtol=0, atol=1e-12)
    assert np.abs(with_offsets[:, :2] - log((0.0, 0.0), (0.0, 0.0))[:, :2]).max() > 3e-4


def test_encoder_offsets_are_refused_when_malformed():
    with pytest.raises(ValueError, match="offsets"):
        JointEncoder(offsets=(0.1,))
    with pytest.raises(ValueError, match="offsets"):
        JointEncoder(offsets=(0.0, float("nan")))
