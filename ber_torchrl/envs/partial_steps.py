"""TorchRL's partial steps, honoured by an env: the rows a rollout does not step cost nothing.

``EnvBase.step`` hands a batch-locked env the rows to step as ``"_step"`` ([*B] bool) and
trusts its ``_step`` with the others. ``rollout`` leaves out the rows whose episode has
ended (``break_when_all_done``), and ``trials.run_trial`` the rows a backward trial does not
run (BER's P_b draw said no). An env that ignores the key steps every row, and the trial
masks the extra rows out; one that honours it simulates only the named rows and gives the
others back as they came, reward 0 (TorchRL's own ``_skip_tensordict``), so that a row that
is done stays done and the rollout never steps it again. One helper gives them back,
:func:`keep_unstepped`, whether the env batches its rows (the snake) or steps them one by one
(the goal-gymnasium env).
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase

STEP_KEY = "_step"


def stepped_rows(env: EnvBase, tensordict: TensorDictBase) -> torch.Tensor | None:
    """The rows to step, ``[*B]`` bool (TorchRL's ``"_step"``), or None for all of them."""
    rows = tensordict.get(STEP_KEY, None)
    return None if rows is None or rows.all() else rows.reshape(env.batch_size)


def on_rows(
    rows: torch.Tensor | None, function: Callable[..., torch.Tensor], *rowwise: torch.Tensor, **rest
) -> torch.Tensor:
    """``function(*rowwise, **rest)`` of row-wise inputs ``[N, ...]``, computed for ``rows``
    alone (``[*B]`` bool, N = B flattened; None: every row, with no copy). The other rows of
    the result are 0, for :func:`keep_unstepped` to replace."""
    if rows is None:
        return function(*rowwise, **rest)
    flat = rows.reshape(-1)
    result = function(*(x[flat] for x in rowwise), **rest)
    return result.new_zeros(flat.shape[0], *result.shape[1:]).index_put_((flat,), result)


def keep_unstepped(
    tensordict: TensorDictBase, out: TensorDictBase, rows: torch.Tensor | None
) -> TensorDictBase:
    """``out``, a step of every row of ``tensordict`` (a row not stepped: anything of its
    shape), with the rows not in ``rows`` (:func:`stepped_rows`) as they came: each entry as
    ``tensordict`` has it, one it lacks (the reward) 0 (a where per entry: no copy made first)."""
    if rows is None:
        return out

    def kept(new: torch.Tensor, given: torch.Tensor | None) -> torch.Tensor:
        mask = rows.reshape(*rows.shape, *(1,) * (new.dim() - rows.dim()))
        return torch.where(mask, new, 0 if given is None else given)

    return out.apply(kept, tensordict, default=None)
