"""The MDB's unit actions: network outputs in [0, 1] and actions in [-1, 1]."""

import numpy as np

from pbga_torch.mdb import action_to_unit, unit_to_action


def test_actions_and_unit_actions_map_onto_each_other_and_clip():
    np.testing.assert_allclose(action_to_unit([-1.0, 0.0, 1.0]), [0.0, 0.5, 1.0])
    np.testing.assert_allclose(unit_to_action([0.0, 0.5, 1.0]), [-1.0, 0.0, 1.0])
    np.testing.assert_allclose(unit_to_action(action_to_unit([-0.3, 0.7])), [-0.3, 0.7])
    np.testing.assert_allclose(unit_to_action([-0.5, 1.5]), [-1.0, 1.0])
