"""Shared checks for the blocks/ tests, exposed as fixtures (the tests folders have no
__init__.py)."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator


@pytest.fixture
def check_held_correction():
    """``check(controller, fix_inputs, step)``: a sampled ``robust_tracking`` controller
    block applies the held correction δ and stores the law's next one. ``fix_inputs``
    fixes the block's inputs in a context; ``step(correction)`` is the law's
    ``(result, δ_next)`` at those inputs. Initialization stores δ1 = step(None); one tick
    applies δ1 (the actuation is step(δ1)'s torque) and stores δ2."""

    def check(controller, fix_inputs, step):
        simulator = Simulator(controller)
        context = simulator.get_mutable_context()
        fix_inputs(context)
        simulator.Initialize()  # the initialization update: δ0 = 0 → δ1
        _, expected_first = step(None)
        held = controller.GetOutputPort("model_correction").Eval(context)
        np.testing.assert_allclose(held, expected_first, rtol=1e-12, atol=1e-15)
        assert np.abs(held).max() > 0.0
        simulator.AdvanceTo(controller.period)  # one tick: uses δ1, stores δ2
        result, expected_second = step(held)
        np.testing.assert_allclose(controller.GetOutputPort("actuation").Eval(context),
                                   result.torque, rtol=1e-12)
        np.testing.assert_allclose(controller.GetOutputPort("model_correction").Eval(context),
                                   expected_second, rtol=1e-12, atol=1e-15)

    return check
