"""Eq. 7: the friction law and its Jacobian, which the stability check reads."""

import pytest
import torch

from ber_torchrl.envs.physics.friction import FrictionParams, friction_density, friction_jacobian


@pytest.mark.parametrize("mu_b", [0.2, 0.35])  # isotropic forward/backward, and not
def test_friction_jacobian_is_the_derivative_of_the_friction_law(mu_b):
    friction = FrictionParams(mu_b=mu_b)
    u = torch.randn(3, 2, 16, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    u = u * torch.logspace(-3, 0, 16, dtype=torch.float64)  # from near rest to 1 m/s
    jacobian = friction_jacobian(u, friction)
    eps = 1e-7
    for direction in range(2):
        step = torch.zeros_like(u)
        step[:, direction] = eps
        difference = friction_density(u + step, friction) - friction_density(u - step, friction)
        torch.testing.assert_close(jacobian[:, :, direction], difference / (2 * eps))
