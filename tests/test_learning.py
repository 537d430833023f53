"""Each algorithm learns: the mean return of its last 100 training episodes passes a threshold in a fixed budget.

Thresholds were set from three seeds (0, 1, 2) with these settings, mean return at the budget:

    CartPole-v1          PPOKFAC 40960 steps: 143, 245, 217   ACKTR 40960: 205, 162, 175   PPOSGD 20480: 171, 173, 176
    InvertedPendulum-v5  PPOKFAC 40960 steps: 243, 223, 223   ACKTR 40960: 132, 139, 143   PPOSGD 20480: 131, 149, 113

(PPOSGD's returns at 21504 steps, the nearest measured point to its budget.) Random play scores about 22 and 8.
"""

import numpy as np
import pytest

from sb3_kfac import ACKTR, PPOKFAC, PPOSGD


@pytest.mark.parametrize(
    "algo, env_id, budget, threshold",
    [
        (PPOKFAC, "CartPole-v1", 40960, 100),
        (ACKTR, "CartPole-v1", 40960, 110),
        (PPOSGD, "CartPole-v1", 20480, 110),
        (PPOKFAC, "InvertedPendulum-v5", 40960, 150),
        (ACKTR, "InvertedPendulum-v5", 40960, 90),
        (PPOSGD, "InvertedPendulum-v5", 20480, 80),
    ],
)
def test_reaches_the_return_threshold(algo, env_id, budget, threshold):
    model = algo("MlpPolicy", env_id, n_steps=1024, seed=0)
    model.learn(budget)
    mean_return = np.mean([episode["r"] for episode in model.ep_info_buffer])
    assert mean_return >= threshold, f"{algo.__name__} on {env_id}: {mean_return:.1f} < {threshold} after {budget} steps"
