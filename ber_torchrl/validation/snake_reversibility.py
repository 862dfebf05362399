"""Reversibility of the snake (paper Eq. 2, Fig. 5A) for both back-step maps, measured on
the twins that R_b stores.

The paper's f(a) = (b_{a,1}, b_{a,2}, −c) keeps the biases; the exact map ã = (b_{t−1}, −c)
takes them from s_t's history, so that the twin's period ramps b_t → b_{t−1}, the reverse of
the forward ramp b_{t−1} → b_t of Eq. 9. K is ``ber_torchrl.reversibility``'s, on the twins
of its random trials (``--batch`` robots, ``--steps`` periods each, from the default start),
on the COM position (the goal space) and the pose (x̄, ȳ, (L/2)·θ̄); beside it, for the
snake only: the correlation of the twin's heading change θ̄_t − θ̄_{t+1} with the simulated
one θ̄_b − θ̄_{t+1}, K apart for the twins that start a reversed episode (they carry a zero
history, the reversed episode's start), and a forward trajectory with its replay under each
map from its real end state.

    python -m ber_torchrl.validation.snake_reversibility [--batch 256 --steps 30 --seed 0]
        [--wiring per_actuator]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402
from tensordict import TensorDictBase  # noqa: E402

from ber_torchrl.envs.physics.params import DEFAULT_WIRING, WIRINGS  # noqa: E402
from ber_torchrl.envs.physics.pneumatic import PneumaticParams  # noqa: E402
from ber_torchrl.envs.snake import SoftSnakeEnv  # noqa: E402
from ber_torchrl.envs.snake_state import com, heading  # noqa: E402
from ber_torchrl.envs.snake_task import BACK_STEPS as MAPS  # noqa: E402
from ber_torchrl.reversibility import (  # noqa: E402
    GOAL_SPACE,
    TABLE_HEAD,
    random_trials,
    row,
    twin_k,
)
from ber_torchrl.transforms import BackStep  # noqa: E402


def random_episodes(
    batch: int, steps: int, seed: int, params: PneumaticParams | None = None
) -> TensorDictBase:
    """``batch`` episodes of ``steps`` periods under uniform random actions, ``[batch, T]``."""
    env = SoftSnakeEnv(batch_size=batch, max_steps=steps, seed=seed, params=params)
    return random_trials(env, seed)


def measure(
    trajectory: TensorDictBase, back_step: str, params: PneumaticParams | None = None
) -> dict[str, torch.Tensor]:
    """Per twin: K on position and pose, the twin's and the simulated heading change, and
    whether it starts a reversed episode."""
    env = SoftSnakeEnv(batch_size=trajectory.shape[0], params=params, back_step=back_step)
    twins = BackStep(env).back_step(trajectory)
    s_from, s_to, s_b = twins["state"], twins["next", "state"], env.restep(twins)
    k = twin_k(env, twins, s_b)
    out = {"starts": twins["step_count"].reshape(-1) == 0}
    out |= {"position": k[GOAL_SPACE], "pose": k["pose"]}
    out["twin_turn"] = heading(s_to) - heading(s_from)
    out["simulated_turn"] = heading(s_b) - heading(s_from)
    return out


def replay_paths(
    periods: int, seed: int, params: PneumaticParams | None = None
) -> dict[str, torch.Tensor]:
    """COM paths [periods + 1, 2]: a trajectory under random biases with c = +1 (so that it
    goes somewhere), and its replay under each map's twins from its real end state."""
    env = SoftSnakeEnv(max_steps=periods, seed=seed, params=params)
    g = torch.Generator().manual_seed(seed + 1)
    td, steps = env.reset(), []
    for _ in range(periods):
        action = torch.rand(3, generator=g) * 2 - 1
        action[2] = 1.0
        td["action"] = action
        td = env.step(td)
        steps.append(td.clone())
        td = env.step_mdp(td)
    trajectory = torch.stack(steps)
    paths = {"forward": torch.cat([com(trajectory["state"]), com(td["state"])[None]])}
    for name in MAPS:
        mapped = SoftSnakeEnv(max_steps=periods, params=params, back_step=name)
        twins = BackStep(mapped, cut_at_goal=False).back_step(trajectory)
        back, path = td.clone(), [com(td["state"])]
        for action in twins["action"]:
            back["action"] = action
            back = env.step_mdp(env.step(back))
            path.append(com(back["state"]))
        paths[name] = torch.stack(path)
    return paths


def _correlation(a: torch.Tensor, b: torch.Tensor) -> float:
    return torch.corrcoef(torch.stack([a, b]))[0, 1].item()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/results/snake"))
    parser.add_argument("--wiring", choices=sorted(WIRINGS), default=DEFAULT_WIRING)
    args = parser.parse_args()
    torch.set_num_threads(1)
    params = PneumaticParams(wiring=WIRINGS[args.wiring])
    trajectory = random_episodes(args.batch, args.steps, args.seed, params)
    measured = {name: measure(trajectory, name, params) for name in MAPS}
    paths = replay_paths(20, args.seed, params)

    rows, turns = [], []
    for name, m in measured.items():
        inner = ~m["starts"]
        rows += [
            row(f"{name} f, COM position, all twins", m["position"]),
            row(f"{name} f, COM position, after the reversed start", m["position"][inner]),
            row(f"{name} f, pose (x̄, ȳ, L θ̄ / 2), all twins", m["pose"]),
            row(f"{name} f, pose, after the reversed start", m["pose"][inner]),
        ]
        turns.append(
            f"| {name} f | {_correlation(m['twin_turn'], m['simulated_turn']):.2f} "
            f"| {_correlation(m['twin_turn'][inner], m['simulated_turn'][inner]):.2f} |"
        )
    start = paths["forward"][0]
    travelled = torch.linalg.vector_norm(paths["forward"][-1] - start)
    missed = {name: torch.linalg.vector_norm(paths[name][-1] - start) for name in MAPS}

    args.out.mkdir(parents=True, exist_ok=True)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(*paths["forward"].T, "o-", ms=3, label="forward, random biases, c=+1")
    for name, style in (("paper", "s--"), ("exact", "^:")):
        left.plot(*paths[name].T, style, ms=3, label=f"replay of the twins, {name} f")
    left.plot(*start, "k*", ms=12, label="start")
    left.set(xlabel="x (m)", ylabel="y (m)", title="20 periods and their reversal")
    left.axis("equal")
    left.legend(fontsize=8)
    for name, alpha in (("paper", 0.7), ("exact", 0.5)):
        k = measured[name]["position"].clamp(max=2).numpy()
        right.hist(k, bins=60, alpha=alpha, label=f"{name} f")
    right.axvline(1.0, color="k", lw=1)
    right.set(xlabel="K on the COM position (clipped at 2)", ylabel="twins", title="K of Eq. 2")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "reversibility.png", dpi=120)

    text = "\n".join(
        [
            "# Reversibility (Eq. 2, Fig. 5A), on the twins R_b stores",
            "",
            f"Command: `python -m ber_torchrl.validation.snake_reversibility --batch {args.batch} "
            f"--steps {args.steps} --seed {args.seed} --wiring {args.wiring}`",
            "",
            f"Robot: the `{args.wiring}` wiring (`ber_torchrl.envs.physics.params.WIRINGS`).",
            "",
            "Each twin of a random-action episode (back-stepped and cut at its goal, as R_b "
            "stores it) is re-stepped through the simulator from its stored state and history "
            "(K as `python -m ber_torchrl.reversibility` measures it for any env: "
            "`docs/reversibility.md`). "
            "The paper's f keeps the biases, (b_t, −c); the exact f reverses the pressure ramp "
            "of Eq. 9, (b_{t−1}, −c). A twin that starts its reversed episode carries a zero "
            "history, so its ramp starts from zero bias under either map.",
            "",
            *TABLE_HEAD,
            *rows,
            "",
            "Correlation of the twin's heading change with the simulated one:",
            "",
            "| map | all twins | after the reversed start |",
            "|---|---|---|",
            *turns,
            "",
            f"Replay of 20 periods (random biases, c = +1, {travelled:.4f} m travelled) from its "
            f"real end state: the start is missed by {missed['paper']:.4f} m under the paper's "
            f"f and by {missed['exact']:.4f} m under the exact f. Figure: `reversibility.png`.",
        ]
    )
    (args.out / "reversibility.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
