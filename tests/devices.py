"""What the device tests share: the GPU marker, where a learner's tensors live, and the
audit of the package's own tensor factories."""

import sys

import pytest
import torch
from torch.overrides import TorchFunctionMode

GPU = pytest.mark.skipif(
    not torch.cuda.is_available(), reason="no GPU here (torch.cuda.is_available() is False)"
)
DEVICES = ["cpu", pytest.param("cuda", marks=GPU)]

#: The torch functions that make a tensor, and take ``device``.
FACTORIES = {
    torch.arange,
    torch.empty,
    torch.eye,
    torch.full,
    torch.linspace,
    torch.ones,
    torch.rand,
    torch.randint,
    torch.randn,
    torch.tensor,
    torch.zeros,
}


def modules(learner) -> dict[str, torch.nn.Module]:
    """The learner's modules that hold tensors: its loss (networks, targets), exploration
    and PPO's advantage."""
    parts = {"loss": learner.loss, "explore_policy": learner.explore_policy}
    return parts | ({"advantage": learner.advantage} if learner.advantage is not None else {})


def off_device(learner, device: torch.device) -> list[str]:
    """Each parameter and buffer of the learner that is not on ``device``."""
    return [
        f"{name}.{key} on {tensor.device}"
        for name, module in modules(learner).items()
        for key, tensor in [*module.named_parameters(), *module.named_buffers()]
        if tensor.device != device
    ]


class UndevicedFactories(TorchFunctionMode):
    """Records each call of a :data:`FACTORIES` function made by the package's own code
    without a device: on ``device=cuda`` such a tensor lands on the CPU."""

    def __init__(self) -> None:
        super().__init__()
        self.sites: set[str] = set()

    def __torch_function__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        if func in FACTORIES and kwargs.get("device") is None:
            caller = sys._getframe(1)
            path = caller.f_code.co_filename.replace("\\", "/")
            if "/ber_torchrl/" in path and "/site-packages/" not in path:
                where = path.rsplit("/ber_torchrl/", 1)[1]
                self.sites.add(f"{where}:{caller.f_lineno} ({func.__name__})")
        return func(*args, **kwargs)
