"""Reversibility of the snake (paper Eq. 2, Fig. 5A): how well ã = (b_{a,1}, b_{a,2}, −c)
undoes a step.

For a state s_t, an action a and s_{t+1} = step(s_t, a), the back step s_b = step(s_{t+1}, ã)
gives K = ‖s_b − s_t‖ / ‖s_{t+1} − s_t‖, measured on the COM position (the goal space) and
on the pose (x̄, ȳ, (L/2)·θ̄). States are those of episodes under uniform random actions
(every step of ``--steps`` steps of ``--batch`` robots from the default start); actions are
uniform in [−1, 1]³. Also draws one forward trajectory and its back-stepped replay.

    python -m ber_torchrl.studies.snake_reversibility [--batch 256 --steps 10 --seed 0]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from ber_torchrl.envs.snake import SoftSnakeEnv  # noqa: E402


def _act(env: SoftSnakeEnv, td, action: torch.Tensor):
    td = td.clone()
    td["action"] = action
    return env.step(td)["next"]


def _pose_gap(a: torch.Tensor, b: torch.Tensor, length: float) -> tuple[torch.Tensor, torch.Tensor]:
    position = torch.linalg.vector_norm(a[..., :2] - b[..., :2], dim=-1)
    pose = torch.linalg.vector_norm(
        torch.cat([a[..., :2] - b[..., :2], 0.5 * length * (a[..., 2:3] - b[..., 2:3])], -1), dim=-1
    )
    return position, pose


def measure_k(batch: int, steps: int, seed: int) -> dict[str, torch.Tensor]:
    """K per transition, keyed by ``{position,pose}/{random,repeated}``: a random action, or
    one that repeats the previous biases (b_pre = b, so ã replays the shapes exactly
    backwards and only inertia and the velocity at the start break the reversal)."""
    env = SoftSnakeEnv(batch_size=batch, seed=seed)
    g = torch.Generator().manual_seed(seed)
    length = env.params.length
    td = env.reset()
    k: dict[str, list[torch.Tensor]] = {}
    for _ in range(steps):
        random = torch.rand(batch, 3, generator=g) * 2 - 1
        repeated = torch.cat([td["action_history"][:, :2], random[:, 2:]], dim=-1)
        for kind, action in (("random", random), ("repeated", repeated)):
            forward = _act(env, td, action)
            back = _act(env, forward, env.back_step_action(td["state"], action, forward["state"]))
            moved = _pose_gap(forward["state"], td["state"], length)
            missed = _pose_gap(back["state"], td["state"], length)
            for space, m, d in zip(("position", "pose"), missed, moved, strict=True):
                k.setdefault(f"{space}/{kind}", []).append(m / d)
        td = _act(env, td, torch.rand(batch, 3, generator=g) * 2 - 1)
    return {key: torch.cat(value) for key, value in k.items()}


def reversed_replay(periods: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """COM paths [periods + 1, 2] of a trajectory under random biases with c = +1 (so that
    it goes somewhere) and of its back-stepped replay (ã_{T−1}, …, ã_0 from the end, the
    history carried by the replay itself)."""
    env = SoftSnakeEnv(seed=seed)
    g = torch.Generator().manual_seed(seed + 1)
    td = env.reset()
    path, actions = [td["state"][:2]], []
    for _ in range(periods):
        action = torch.rand(3, generator=g) * 2 - 1
        action[2] = 1.0
        td = _act(env, td, action)
        path.append(td["state"][:2])
        actions.append(action)
    back_path = [td["state"][:2]]
    for action in reversed(actions):
        td = _act(env, td, env.back_step_action(None, action, None))
        back_path.append(td["state"][:2])
    return torch.stack(path), torch.stack(back_path)


def summary(name: str, k: torch.Tensor) -> str:
    q = torch.quantile(k, torch.tensor([0.5, 0.95]))
    return (
        f"| {name} | {k.numel()} | {q[0]:.3f} | {q[1]:.3f} | {k.max():.3f} "
        f"| {100 * (k < 1).float().mean():.1f} % |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=Path("docs/results/snake"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    k = measure_k(args.batch, args.steps, args.seed)
    forward, backward = reversed_replay(20, args.seed)

    args.out.mkdir(parents=True, exist_ok=True)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4))
    left.plot(forward[:, 0], forward[:, 1], "o-", ms=3, label="forward, random biases, c=+1")
    left.plot(backward[:, 0], backward[:, 1], "s--", ms=3, label="back-stepped replay")
    left.plot(*forward[0], "k*", ms=12, label="start")
    left.set(xlabel="x (m)", ylabel="y (m)", title="20 periods and their reversal")
    left.axis("equal")
    left.legend(fontsize=8)
    for key, alpha in (("position/random", 0.7), ("position/repeated", 0.5)):
        right.hist(k[key].clamp(max=2).numpy(), bins=60, alpha=alpha, label=key)
    right.axvline(1.0, color="k", lw=1)
    right.set(xlabel="K (clipped at 2)", ylabel="transitions", title="K of Eq. 2 per transition")
    right.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "reversibility.png", dpi=120)

    gap = torch.linalg.vector_norm(backward[-1] - forward[0])
    travelled = torch.linalg.vector_norm(forward[-1] - forward[0])
    text = "\n".join(
        [
            "# Reversibility (Eq. 2, Fig. 5A)",
            "",
            f"Command: `python -m ber_torchrl.studies.snake_reversibility --batch {args.batch} "
            f"--steps {args.steps} --seed {args.seed}`",
            "",
            "| K measured on | transitions | median | 95th pct | max | K < 1 |",
            "|---|---|---|---|---|---|",
            summary("COM position, random a", k["position/random"]),
            summary("pose (x̄, ȳ, L θ̄ / 2), random a", k["pose/random"]),
            summary("COM position, a repeats b_pre", k["position/repeated"]),
            summary("pose, a repeats b_pre", k["pose/repeated"]),
            "",
            "Replay of 20 periods (random biases, c = +1): the start is missed by "
            f"{gap:.4f} m after travelling {travelled:.4f} m. Figure: `reversibility.png`.",
        ]
    )
    (args.out / "reversibility.md").write_text(text + "\n")
    print(text)


if __name__ == "__main__":
    main()
